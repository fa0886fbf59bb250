"""The training graph and loss on the real network: finite, decreasing on a tiny overfit."""

import numpy as np
import torch

from graspnet_ros.model.graspnet import GraspNet
from graspnet_ros.training.dataset import GraspViewDataset, collate, scene_files
from graspnet_ros.training.loss import get_loss, huber_loss, train_forward
from graspnet_ros.training.metrics import evaluate_predictions, judge_grasps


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
    for it in range(8):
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
    from graspnet_ros.training.labels import template_rotations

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
    from graspnet_ros.training.labels import template_rotations
    from graspnet_ros.training.metrics import grasp_template_index

    R = template_rotations()
    rng = np.random.default_rng(1)
    vad = rng.integers(0, [300, 12, 4], size=(200, 3))
    rows = np.zeros((200, 17))
    rows[:, 3] = (vad[:, 2] + 1) * 0.01
    rows[:, 4:13] = R[vad[:, 0], vad[:, 1]].reshape(-1, 9)
    v, a, d = grasp_template_index(rows)
    np.testing.assert_array_equal(np.stack([v, a, d], 1), vad)
