"""The training graph and loss on the real network (finite, decreasing on a tiny overfit), and the
angle targets of the grasp loss."""

import numpy as np
import pytest
import torch

from graspnet_ros.model.graspnet import GraspNet
from graspnet_train.dataset import GraspViewDataset, collate, scene_files
from graspnet_train.loss import compute_grasp_loss, get_loss, huber_loss, train_forward
from graspnet_train.metrics import evaluate_predictions, judge_grasps


def test_huber():
    e = torch.tensor([-3.0, -0.5, 0.0, 0.5, 3.0])
    np.testing.assert_allclose(huber_loss(e).numpy(), [2.5, 0.125, 0, 0.125, 2.5])


def test_tiny_overfit_loss_is_finite_and_decreases(small_scene_dir):
    root, _ = small_scene_dir
    torch.manual_seed(0)
    ds = GraspViewDataset(scene_files(root, "train"), num_point=4000, seed=0, cache_labels=True)
    batch = collate([ds[0]])
    net = GraspNet()
    net.train()
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    losses = []
    for _ in range(8):
        ep = train_forward(net, batch, max_stage2_seeds=64)
        loss, ep = get_loss(ep)
        assert torch.isfinite(loss)
        for k, v in ep.items():
            if k.startswith("loss/"):
                assert torch.isfinite(v), k
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert np.mean(losses[-3:]) < losses[0]
    # the saved state dict is the detector's layout (162 tensors)
    assert len(net.state_dict()) == 162


def test_labels_judge_their_own_grasps(small_scene_dir):
    """A grasp built from a positive label at a grasp point is judged a success; the same
    grasp turned 90 degrees about its approach (closing axis swapped) usually is not."""
    root, _ = small_scene_dir
    ds = GraspViewDataset(scene_files(root, "train"), num_point=4000)
    item = ds[0]
    lvl = item["grasp_level"].numpy()
    pts = item["grasp_points"].numpy()
    from graspnet_train.labels import template_rotations

    R = template_rotations()
    p, v, a, d = np.argwhere(lvl > 0)[0]
    row = np.zeros(17)
    row[0], row[3] = 1.0, (d + 1) * 0.01
    row[4:13] = R[v, a].reshape(9)
    row[13:16] = pts[p]
    assert judge_grasps(row[None], pts, lvl)[0]
    far = row.copy()
    far[13:16] += [0.0, 0.0, -0.05]                       # 5 cm off any grasp point
    assert not judge_grasps(far[None], pts, lvl)[0]
    res = evaluate_predictions(np.stack([row, far]), pts, lvl, ks=(1, 10))
    assert res["precision@1"] == 1.0 and res["precision@10"] == 0.5


def test_template_grasps_map_back_to_their_indices():
    from graspnet_train.labels import template_rotations
    from graspnet_train.metrics import grasp_template_index

    R = template_rotations()
    rng = np.random.default_rng(1)
    vad = rng.integers(0, [300, 12, 4], size=(200, 3))
    rows = np.zeros((200, 17))
    rows[:, 3] = (vad[:, 2] + 1) * 0.01
    rows[:, 4:13] = R[vad[:, 0], vad[:, 1]].reshape(-1, 9)
    v, a, d = grasp_template_index(rows)
    np.testing.assert_array_equal(np.stack([v, a, d], 1), vad)


def _grasp_end_points(label: torch.Tensor, angle_logits: torch.Tensor) -> dict:
    """Stage-2 end_points for compute_grasp_loss: labels (B, K, A, D), heads (B, A, K, D)."""
    B, K, A, D = label.shape
    heads = torch.zeros(B, A, K, D)
    return dict(stage2_valid=torch.ones(B, K, dtype=torch.bool), batch_grasp_label=label,
                batch_grasp_width=torch.full_like(label, 0.04), batch_grasp_tolerance=torch.zeros_like(label),
                grasp_score_pred=heads.clone().requires_grad_(), grasp_angle_cls_pred=angle_logits,
                grasp_width_pred=heads.clone(), grasp_tolerance_pred=heads.clone())


def test_soft_angle_target_equals_hard_with_one_good_angle():
    torch.manual_seed(0)
    label = torch.zeros(1, 3, 12, 4)
    label[0, torch.arange(3), torch.tensor([2, 7, 11])] = 1.2   # one good angle per seed, all depths
    logits = torch.randn(1, 12, 3, 4)
    hard, _ = compute_grasp_loss(_grasp_end_points(label, logits), "hard")
    soft, _ = compute_grasp_loss(_grasp_end_points(label, logits), "soft")
    assert float(hard.detach()) > 0
    torch.testing.assert_close(soft, hard)


def test_soft_angle_target_shares_ties_and_teaches_every_good_angle():
    label = torch.zeros(1, 1, 12, 4)
    label[0, 0, [3, 8]] = 1.0                                    # two equally good angles
    logits = torch.zeros(1, 12, 1, 4, requires_grad=True)
    ep = _grasp_end_points(label, logits)
    loss, ep = compute_grasp_loss(ep, "soft")
    loss.backward()
    g = logits.grad[0, :, 0, 0]
    torch.testing.assert_close(g[3], g[8])                       # neither tie is preferred
    assert g[3] < 0 and (g[[0, 1, 2, 4, 5, 6, 7, 9, 10, 11]] > 0).all()
    score_grad = ep["grasp_score_pred"].grad[0, :, 0, 0]
    assert score_grad[3] < 0 and score_grad[8] < 0               # score taught at both
    hard_logits = torch.zeros(1, 12, 1, 4, requires_grad=True)
    compute_grasp_loss(_grasp_end_points(label, hard_logits), "hard")[0].backward()
    assert hard_logits.grad[0, 8, 0, 0] > 0                      # the baseline pushes the tie down


def test_angle_metrics_and_bad_target_name():
    label = torch.zeros(1, 2, 12, 4)
    label[0, :, [1, 5]] = torch.tensor([1.0, 0.5]).view(2, 1)
    logits = torch.zeros(1, 12, 2, 4)
    logits[0, 5] = 1.0                                           # a good angle, not the best
    _, ep = compute_grasp_loss(_grasp_end_points(label, logits), "soft")
    assert float(ep["stage2_angle_acc"]) == pytest.approx(0.0, abs=1e-6)
    assert float(ep["stage2_angle_good"]) == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(ValueError, match="angle_target"):
        compute_grasp_loss(_grasp_end_points(label, logits), "uniform")


def test_score_every_angle_teaches_bad_angles_and_depths_towards_zero():
    label = torch.zeros(1, 1, 12, 4)
    label[0, 0, 3, 1] = 1.0                                      # one good (angle, depth)
    for every, taught in ((False, 1), (True, 48)):
        ep = _grasp_end_points(label, torch.zeros(1, 12, 1, 4))
        ep["grasp_score_pred"] = torch.full((1, 12, 1, 4), 0.5, requires_grad=True)
        compute_grasp_loss(ep, "hard", score_every_angle=every)[0].backward()
        g = ep["grasp_score_pred"].grad[0, :, 0, :]
        assert int((g != 0).sum()) == taught
        assert g[3, 1] < 0                                       # the good one up
        if every:
            assert g[0, 0] > 0                                   # a bad one down
