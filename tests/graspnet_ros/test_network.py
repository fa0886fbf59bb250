"""Network structure, checkpoint compatibility, fused layers and decode."""

from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from graspnet_ros.model import backbone
from graspnet_ros.model.backbone import SharedMLP
from graspnet_ros.model.checkpoint import CheckpointMismatchError, load_checkpoint, save_checkpoint
from graspnet_ros.model.decode import pred_decode
from graspnet_ros.model.graspnet import GraspNet, batch_viewpoint_params_to_matrix, generate_grasp_views

REPO = Path(__file__).resolve().parents[2]
TSV = REPO.parent / "shared" / "reference" / "graspnet_state_dict.tsv"


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    n = GraspNet().eval()
    _randomise_bn(n)
    return n


def _randomise_bn(model):
    g = torch.Generator().manual_seed(1)
    for m in model.modules():
        if isinstance(m, (torch.nn.BatchNorm1d, torch.nn.BatchNorm2d)):
            c = m.num_features
            m.running_mean.copy_(torch.randn(c, generator=g) * 0.1)
            m.running_var.copy_(torch.rand(c, generator=g) + 0.5)
            m.weight.data.copy_(torch.rand(c, generator=g) + 0.5)
            m.bias.data.copy_(torch.randn(c, generator=g) * 0.1)


@pytest.fixture(scope="module")
def cloud():
    rng = np.random.default_rng(0)
    n = 2500
    p = np.stack([rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n), 0.5 + rng.uniform(-0.03, 0.03, n)], 1)
    return torch.from_numpy(p.astype(np.float32))[None]


@pytest.fixture(scope="module")
def end_points(net, cloud):
    with torch.inference_mode():
        return net({"point_clouds": cloud})


def test_state_dict_manifest_equals_reference(net):
    if not TSV.is_file():
        pytest.skip(f"reference manifest not found at {TSV}")
    ref = [tuple(line.split("\t")) for line in TSV.read_text().strip().splitlines()]
    mine = [(k, str(list(v.shape)), str(v.dtype).replace("torch.", "")) for k, v in net.state_dict().items()]
    assert len(mine) == 162
    assert mine == ref
    assert sum(p.numel() for p in net.parameters()) == 1025964


def test_end_point_shapes(end_points):
    ep = end_points
    assert ep["sa1_xyz"].shape == (1, 2048, 3) and ep["sa1_features"].shape == (1, 128, 2048)
    assert ep["sa2_features"].shape == (1, 256, 1024)
    assert ep["sa3_features"].shape == (1, 256, 512) and ep["sa4_features"].shape == (1, 256, 256)
    assert ep["fp2_features"].shape == (1, 256, 1024) and ep["fp2_xyz"].shape == (1, 1024, 3)
    assert ep["objectness_score"].shape == (1, 2, 1024)
    assert ep["view_score"].shape == (1, 1024, 300)
    assert ep["grasp_top_view_rot"].shape == (1, 1024, 3, 3)
    for k in ("grasp_score_pred", "grasp_angle_cls_pred", "grasp_width_pred", "grasp_tolerance_pred"):
        assert ep[k].shape == (1, 12, 1024, 4)
    assert torch.equal(ep["sa2_inds"][0], torch.arange(1024))  # FPS of an FPS-ordered set


def test_fused_mlp_equals_conv_bn_relu():
    torch.manual_seed(3)
    mlp = SharedMLP([7, 16, 32]).eval()
    _randomise_bn(mlp)
    x = torch.randn(1, 7, 50, 8)
    ref = x
    for layer in mlp.layers():
        ref = F.relu(layer.bn.bn(layer.conv(ref)))
    rows = x.permute(0, 2, 3, 1).reshape(-1, 7)
    got = mlp.forward_rows(rows).reshape(1, 50, 8, 32).permute(0, 3, 1, 2)
    torch.testing.assert_close(got, ref, rtol=1e-5, atol=1e-5)
    pooled = mlp.forward_grouped_max(rows, 8).reshape(1, 50, 32).permute(0, 2, 1)
    torch.testing.assert_close(pooled, ref.amax(-1), rtol=1e-5, atol=1e-5)


def test_split_first_layer_equals_concatenated_rows():
    """The first layer applied to each source row once and then gathered equals the layer
    on the concatenated [xyz; gathered features] rows: two clouds, repeated indices."""
    torch.manual_seed(5)
    mlp = SharedMLP([3 + 24, 32, 48]).eval()
    _randomise_bn(mlp)
    B, N, M, S = 2, 90, 40, 16
    features = torch.randn(B, N, 24)
    idx = torch.randint(0, N, (B, M, S))
    idx[:, :, S // 2:] = idx[:, :, :1]           # kernel padding repeats the first hit
    rel = torch.randn(B, M, S, 3)
    from graspnet_ros.model import point_ops
    rows = torch.cat([rel, point_ops.gather_points(features, idx)], dim=-1).reshape(B * M * S, -1)
    with torch.inference_mode():
        got = mlp.forward_grouped_max_split(rel, features, idx)
        ref = mlp.forward_grouped_max(rows, S)
    assert got.shape == (B * M, 48)
    torch.testing.assert_close(got, ref, rtol=1e-5, atol=1e-5)


def test_split_first_layer_trains_like_the_concatenated_one():
    """In training mode too: the same batch-norm outputs, pooled features, weight gradients
    and running statistics as the layer on the concatenated rows."""
    from graspnet_ros.model import point_ops
    torch.manual_seed(6)
    B, N, M, S = 2, 70, 30, 8
    features = torch.randn(B, N, 16)
    idx = torch.randint(0, N, (B, M, S))
    rel = torch.randn(B, M, S, 3)
    rows = torch.cat([rel, point_ops.gather_points(features, idx)], dim=-1).reshape(B * M * S, -1)
    results = []
    for split in (True, False):
        torch.manual_seed(7)
        mlp = SharedMLP([3 + 16, 24, 32]).train()
        out = mlp.forward_grouped_max_split(rel, features, idx) if split else mlp.forward_grouped_max(rows, S)
        out.square().sum().backward()
        results.append((out.detach(), [p.grad.clone() for p in mlp.parameters()],
                        [b.clone() for b in mlp.buffers()]))
    (o1, g1, b1), (o2, g2, b2) = results
    torch.testing.assert_close(o1, o2, rtol=1e-5, atol=1e-5)
    for a, b in zip(g1 + b1, g2 + b2):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-4)


def test_split_first_layers_leave_the_network_outputs(net, cloud, end_points):
    """The whole network with split first layers against the concatenated formulation."""
    with torch.inference_mode(), backbone.concatenated_first_layers():
        ref = net({"point_clouds": cloud})
    for key in ("sa2_features", "sa3_features", "sa4_features", "fp2_features", "objectness_score",
                "grasp_score_pred", "grasp_width_pred"):
        torch.testing.assert_close(end_points[key], ref[key], rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(pred_decode(end_points)[0], pred_decode(ref)[0], rtol=1e-4, atol=1e-5)


def test_crop_dedup_equals_dense(net, end_points):
    crop = net.grasp_generator.crop
    ep = end_points
    idx_args = (ep["input_xyz"][0], ep["fp2_xyz"][0, :200], ep["grasp_top_view_rot"][0, :200])
    from graspnet_ros.model import point_ops
    idx = point_ops.cylinder_query(0.05, -0.02, [0.01, 0.02, 0.03, 0.04], 64, ep["input_xyz"],
                                   ep["fp2_xyz"][:, :200], ep["grasp_top_view_rot"][:, :200])[0]
    with torch.inference_mode():
        a = crop._dedup(*idx_args, idx)
        b = crop._dense(*idx_args, idx)
    torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("keep", ["objectness", "every third", "none"])
def test_stage2_on_selected_seeds_decodes_the_same_grasps(net, cloud, keep):
    """Stage 2 run only for the seeds decoded gives those seeds' outputs of the full run,
    so the decoded grasps are equal (the detector's path against the official one)."""
    with torch.inference_mode():
        full = net({"point_clouds": cloud})
        stage1 = net.view_estimator({"point_clouds": cloud})
        S = stage1["fp2_xyz"].shape[1]
        seeds = {"objectness": stage1["objectness_score"].argmax(1) == 1,
                 "every third": (torch.arange(S) % 3 == 0)[None],
                 "none": torch.zeros(1, S, dtype=torch.bool)}[keep]
        fast = net.grasp_generator(stage1, seeds)
    for key in ("grasp_score_pred", "grasp_angle_cls_pred", "grasp_width_pred", "grasp_tolerance_pred"):
        assert fast[key].shape == full[key].shape
        torch.testing.assert_close(fast[key][:, :, seeds[0]], full[key][:, :, seeds[0]], rtol=1e-4, atol=1e-5)
        assert not fast[key][:, :, ~seeds[0]].any()
    torch.testing.assert_close(pred_decode(fast, seeds)[0], pred_decode(full, seeds)[0], rtol=1e-4, atol=1e-5)


def test_views_and_rotation_convention():
    v = generate_grasp_views(300)
    assert v.shape == (300, 3)
    torch.testing.assert_close(v.norm(dim=1), torch.ones(300))
    i = 7
    z = (2 * i + 1) / 300 - 1
    phi = (5**0.5 - 1) / 2
    exp = [np.sqrt(1 - z * z) * np.cos(2 * np.pi * i * phi), np.sqrt(1 - z * z) * np.sin(2 * np.pi * i * phi), z]
    np.testing.assert_allclose(v[i].numpy(), exp, rtol=1e-6, atol=1e-6)
    a = torch.tensor([[0.0, 0.0, 1.0], [1.0, 2.0, 0.5]])
    R = batch_viewpoint_params_to_matrix(a, torch.tensor([0.0, 0.3]))
    torch.testing.assert_close(R[:, :, 0], a / a.norm(dim=1, keepdim=True))
    torch.testing.assert_close(R[0, :, 1], torch.tensor([0.0, 1.0, 0.0]))  # degenerate closing axis
    torch.testing.assert_close(torch.linalg.det(R), torch.ones(2))


def test_decode_against_per_seed_reference(end_points):
    ep = dict(end_points)
    rows = pred_decode(ep)[0]
    obj = ep["objectness_score"][0].argmax(0) == 1
    assert rows.shape == (int(obj.sum()), 17)
    seeds = torch.nonzero(obj)[:, 0]
    for r, s in zip(rows[:20], seeds[:20]):
        ang = ep["grasp_angle_cls_pred"][0][:, s, :].argmax(0)  # (4,)
        sc = ep["grasp_score_pred"][0][ang, s, torch.arange(4)]
        d = int(sc.argmax())
        a = int(ang[d])
        tol = ep["grasp_tolerance_pred"][0][a, s, d]
        w = torch.clamp(1.2 * ep["grasp_width_pred"][0][a, s, d], 0, 0.1)
        assert r[0] == pytest.approx(float(sc[d] * tol / 0.05), rel=1e-5)
        assert r[1] == pytest.approx(float(w), rel=1e-6, abs=1e-7)
        assert r[2] == pytest.approx(0.02) and r[16] == -1
        assert r[3] == pytest.approx((d + 1) * 0.01)
        R = batch_viewpoint_params_to_matrix(-ep["grasp_top_view_xyz"][0][s][None],
                                             torch.tensor([a / 12 * np.pi]))[0]
        torch.testing.assert_close(r[4:13], R.reshape(9))
        torch.testing.assert_close(r[13:16], ep["fp2_xyz"][0][s])


def test_save_load_round_trip_identical_outputs(net, cloud, tmp_path):
    p = tmp_path / "ck.tar"
    save_checkpoint(net, p, epoch=18)
    other = GraspNet().eval()
    rep = load_checkpoint(other, p)
    assert rep.ok and rep.num_tensors == 162 and rep.num_parameters == 1025964 and rep.epoch == 18
    small = cloud[:, :2200]
    with torch.inference_mode():
        a = pred_decode(net({"point_clouds": small}))[0]
        b = pred_decode(other({"point_clouds": small}))[0]
    assert torch.equal(a, b)


def test_module_prefix_and_bare_state_dict(net):
    sd = {"module." + k: v for k, v in net.state_dict().items()}
    other = GraspNet()
    rep = load_checkpoint(other, {"model_state_dict": sd})
    assert rep.stripped_prefix and rep.ok
    rep2 = load_checkpoint(GraspNet(), net.state_dict())
    assert rep2.ok and not rep2.stripped_prefix
    for k, v in other.state_dict().items():
        assert torch.equal(v, net.state_dict()[k])


def test_mismatch_refused_with_names(net):
    sd = dict(net.state_dict())
    bad = "grasp_generator.operation.conv3.weight"
    sd[bad] = torch.zeros(30, 128, 1)
    del sd["view_estimator.vpmodule.bn1.bias"]
    sd["extra.weight"] = torch.zeros(1)
    target = GraspNet()
    before = {k: v.clone() for k, v in target.state_dict().items()}
    with pytest.raises(CheckpointMismatchError) as e:
        load_checkpoint(target, sd)
    msg = str(e.value)
    assert bad in msg and "[36, 128, 1]" in msg and "[30, 128, 1]" in msg
    assert "view_estimator.vpmodule.bn1.bias" in msg and "extra.weight" in msg
    assert all(torch.equal(v, before[k]) for k, v in target.state_dict().items())
    rep = load_checkpoint(target, sd, allow_partial=True)
    assert not rep.ok and rep.partial
    assert torch.equal(target.state_dict()["grasp_generator.tolerance.conv3.weight"],
                       net.state_dict()["grasp_generator.tolerance.conv3.weight"])


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_checkpoint(GraspNet(), tmp_path / "nope.tar")


def test_mlp_row_chunking_does_not_change_outputs(monkeypatch):
    """The row chunk of the fused MLPs is a speed knob only: outputs are bit-identical."""
    from graspnet_ros.model import backbone

    torch.manual_seed(4)
    mlp = SharedMLP([131, 128, 128, 256]).eval()
    _randomise_bn(mlp)
    x = torch.randn(64 * 40, 131)
    with torch.inference_mode():
        monkeypatch.setattr(backbone, "_ROW_CHUNK", 1 << 20)
        ref_rows, ref_max = mlp.forward_rows(x), mlp.forward_grouped_max(x, 64)
        for chunk in (64, 500, 2048):
            monkeypatch.setattr(backbone, "_ROW_CHUNK", chunk)
            assert torch.equal(mlp.forward_rows(x), ref_rows)
            assert torch.equal(mlp.forward_grouped_max(x, 64), ref_max)
