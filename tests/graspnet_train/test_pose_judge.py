"""Judging given grasp poses by the label rule (pose_judge.py)."""

import numpy as np

from graspnet_train.labels import GraspLabeler, SceneGeometry, viewpoint_to_matrix
from graspnet_train.metrics import precision_by_rank
from graspnet_train.pose_judge import (
    diagnose_poses,
    evaluate_poses,
    good,
    judge_poses,
    rows_to_world,
    scene_geometry,
)
from graspnet_train.scenes import load_meta, sample_box_surface

TZ = 0.20


def box_geometry(size, centre_xy=(0.5, 0.0)):
    p, n = sample_box_surface(size, 0.004)
    p = p + [centre_xy[0], centre_xy[1], TZ + size[2] / 2]
    return SceneGeometry(p, n, np.zeros(len(p), int), TZ)


def top_down_row(point, closing_angle, depth=0.02):
    """A graspnetAPI row approaching straight down at `point`, closing at `closing_angle`."""
    R = viewpoint_to_matrix(np.array([[0.0, 0.0, -1.0]]), np.array([closing_angle]))[0]
    row = np.zeros(17)
    row[3], row[4:13], row[13:16] = depth, R.ravel(), point
    return row


def narrow_and_wide_grasps():
    """A 4 x 10 x 5 cm box and two top-down grasps on it: closing along world x (4 cm) and
    along world y (10 cm, wider than the 8 cm opening); and which row closes along x."""
    geom = box_geometry((0.04, 0.10, 0.05))
    top = [0.5, 0.0, TZ + 0.05]
    rows = np.stack([top_down_row(top, a) for a in (0.0, np.pi / 2)])
    closing = rows[:, 4:13].reshape(-1, 3, 3)[:, :, 1]
    return geom, rows, int(np.argmax(np.abs(closing[:, 0])))


def test_top_down_grasp_across_the_narrow_side_is_good_and_across_the_wide_side_is_not():
    geom, rows, across_x = narrow_and_wide_grasps()
    levels = judge_poses(rows, geom)
    assert levels[across_x] == 1                    # flat parallel faces: the lowest mu level
    assert levels[1 - across_x] == 0


def test_diagnosis_names_what_would_have_made_each_grasp_good():
    geom = box_geometry((0.04, 0.10, 0.025))
    top = [0.5, 0.0, TZ + 0.025]
    rows = np.stack([top_down_row(top, a, depth) for a, depth in
                     [(0.0, 0.01), (np.pi / 2, 0.01), (0.0, 0.04), (np.pi / 2, 0.04)]])
    closing = rows[:, 4:13].reshape(-1, 3, 3)[:, :, 1]
    narrow = np.abs(closing[:, 0]) > 0.9          # closing along world x, across the 4 cm side
    levels, outcomes = diagnose_poses(np.vstack([rows, top_down_row([0.6, 0.1, TZ + 0.04], 0.0)]), geom)
    np.testing.assert_array_equal(levels[:4], judge_poses(rows, geom))
    # 4 cm deep the fingertips would go 1.5 cm into the table: 1 cm is the fix
    expected = [("good" if n else "wrong_angle") if d < 0.02 else ("wrong_depth" if n else "wrong_angle")
                for n, d in zip(narrow, rows[:, 3])]
    assert outcomes == expected + ["off_surface"]
    # wider than the 8 cm opening at every angle: the open fingers land on its top face
    wide = box_geometry((0.10, 0.10, 0.025))
    assert diagnose_poses(top_down_row(top, 0.0, 0.01)[None], wide)[1] == ["collision"]


def test_rank_good_follows_the_score_order_and_precision_by_rank_averages_per_rank():
    geom, rows, narrow = narrow_and_wide_grasps()
    rows[narrow, 0], rows[1 - narrow, 0] = 0.2, 0.9     # the bad grasp scores higher
    res = evaluate_poses(rows, np.eye(4), geom, ks=(1, 10), nms=False)
    assert res["rank_good"] == [False, True]
    assert res["pose_precision@1"] == 0.0 and res["pose_precision@10"] == 0.5
    # a second view with one good grasp: rank 1 is good in 1 of 2 views, rank 2 exists in one
    assert precision_by_rank([res["rank_good"], [True]], 3) == [0.5, 1.0, None]


def test_grasp_away_from_every_object_is_a_miss():
    geom = box_geometry((0.04, 0.04, 0.04))
    assert judge_poses(top_down_row([0.6, 0.1, TZ + 0.04], 0.0)[None], geom)[0] == 0


def test_judge_agrees_with_the_labels_at_template_poses(small_scene_dir):
    """At a labelled point and an exact template rotation the judge gives the label's level."""
    root, data = small_scene_dir
    geom = scene_geometry(load_meta(root / "scene_000003.npz"))
    lab = GraspLabeler().label(geom, data.labels.points[:6].astype(np.float64),
                               data.labels.obj[:6], with_tolerance=False)
    R = GraspLabeler().R
    rng = np.random.default_rng(0)
    rows, expected = [], []
    for i in range(len(lab.points)):
        positive = np.argwhere(lab.level[i] > 0)
        picks = [tuple(positive[k]) for k in rng.permutation(len(positive))[:10]]
        picks += [(rng.integers(300), rng.integers(12), rng.integers(4)) for _ in range(10)]
        for v, a, d in picks:
            row = np.zeros(17)
            row[3], row[4:13], row[13:16] = 0.01 * (d + 1), R[v, a].ravel(), lab.points[i]
            rows.append(row)
            expected.append(lab.level[i, v, a, d])
    levels = judge_poses(np.array(rows), geom)
    np.testing.assert_array_equal(levels, expected)
    assert (np.array(expected) > 0).any() and (np.array(expected) == 0).any()


def test_rows_to_world_moves_point_and_rotation():
    T = np.eye(4)
    T[:3, :3] = viewpoint_to_matrix(np.array([[0.0, 1.0, 0.0]]), np.array([0.3]))[0]
    T[:3, 3] = [0.1, 0.2, 0.3]
    row = top_down_row([0.01, 0.02, 0.5], 0.2)
    out = rows_to_world(row[None], T)[0]
    np.testing.assert_allclose(out[13:16], T[:3, :3] @ row[13:16] + T[:3, 3])
    np.testing.assert_allclose(out[4:13].reshape(3, 3), T[:3, :3] @ row[4:13].reshape(3, 3))
    assert good(np.array([0, 1, 6]), max_mu=0.6).tolist() == [False, True, False]
