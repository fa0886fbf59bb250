"""GraspArray semantics, NMS against references, collision filter against the dense formulas."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from graspnet_ros.collision import ModelFreeCollisionDetector, dense_collision_mask
from graspnet_ros.grasps import GraspArray, nms_keep


def make_grasps(m, seed=0, spread=0.1, clusters=6):
    rng = np.random.default_rng(seed)
    a = np.zeros((m, 17))
    a[:, 0] = rng.permutation(m) / m + 0.01  # distinct scores
    a[:, 1] = rng.uniform(0.02, 0.09, m)
    a[:, 2] = 0.02
    a[:, 3] = rng.choice([0.01, 0.02, 0.03, 0.04], m)
    base = Rotation.random(clusters, random_state=seed)
    rot = Rotation.from_rotvec(rng.normal(0, 0.35, (m, 3))) * base[rng.integers(0, clusters, m)]
    a[:, 4:13] = rot.as_matrix().reshape(m, 9)
    a[:, 13:16] = rng.uniform(-spread, spread, (m, 3))
    a[:, 16] = -1
    return a.astype(np.float32).astype(np.float64)


def nms_reference(a, tt=0.03, rt=math.radians(30)):
    order = sorted(range(len(a)), key=lambda i: -a[i, 0])
    kept = []
    for i in order:
        ok = True
        for j in kept:
            t = math.sqrt(sum((a[i, 13 + q] - a[j, 13 + q]) ** 2 for q in range(3)))
            tr = float(np.sum(a[i, 4:13] * a[j, 4:13]))
            ang = math.acos(0.5 * (min(max(tr, -1.0), 3.0) - 1.0))
            if t < tt and ang < rt:
                ok = False
                break
        if ok:
            kept.append(i)
    return kept


def test_container_returns_new_objects():
    a = make_grasps(50)
    g = GraspArray(a)
    s = g.sorted_by_score()
    assert s is not g and np.array_equal(g.to_array(), a)  # input untouched
    assert np.all(np.diff(s.scores) <= 0)
    n = g.nms()
    assert n is not g and len(g) == 50
    top = g.top_k(5)
    assert len(top) == 5 and top.scores[0] == a[:, 0].max()
    assert isinstance(g[3], type(g[0])) and g[3].score == a[3, 0]
    assert len(g[:10]) == 10 and len(g[g.scores > 0.5]) == int((a[:, 0] > 0.5).sum())
    assert [x.score for x in g] == list(a[:, 0])
    with pytest.raises(ValueError):
        g.scores[0] = 1.0  # read-only views
    assert len(GraspArray.empty()) == 0 and len(GraspArray.empty().nms()) == 0
    assert np.array_equal(GraspArray.from_array(g.to_array()).to_array(), a)
    np.testing.assert_array_equal(g[0].as_row(), a[0])


def test_transform_moves_every_row():
    a = make_grasps(20, seed=1)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix()
    T[:3, 3] = [0.1, -0.2, 0.3]
    g = GraspArray(a).transformed(T)
    for k in range(20):
        R = a[k, 4:13].reshape(3, 3)
        np.testing.assert_allclose(g.rotations[k], T[:3, :3] @ R, atol=1e-12)
        np.testing.assert_allclose(g.translations[k], T[:3, :3] @ a[k, 13:16] + T[:3, 3], atol=1e-12)
    np.testing.assert_array_equal(g.scores, a[:, 0])
    back = g.transformed(np.linalg.inv(T))
    np.testing.assert_allclose(back.to_array(), a, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nms_matches_quadratic_reference(seed):
    a = make_grasps(300, seed=seed, spread=0.06)
    keep = nms_keep(a)
    assert keep.tolist() == nms_reference(a)
    assert 0 < len(keep) < 300


def test_nms_matches_grasp_nms_package():
    grasp_nms = pytest.importorskip("grasp_nms")
    for seed in range(3):
        a = make_grasps(600, seed=seed, spread=0.08)
        ref = grasp_nms.nms_grasp(a, 0.03, 30.0 / 180.0 * np.pi)
        got = GraspArray(a).nms().to_array()
        np.testing.assert_array_equal(got, ref)


def dense_official(scene, a, voxel, approach_dist, thresh, fw=0.01, fl=0.06):
    """The official model-free collision formulas written out densely (float32 grasp arrays)."""
    g = a.astype(np.float32)
    approach_dist = max(approach_dist, fw)
    T = g[:, 13:16]
    R = g[:, 4:13].reshape(-1, 3, 3)
    heights = g[:, 2][:, np.newaxis]
    depths = g[:, 3][:, np.newaxis]
    widths = g[:, 1][:, np.newaxis]
    targets = scene[np.newaxis, :, :] - T[:, np.newaxis, :]
    targets = np.matmul(targets, R)
    mask1 = (targets[:, :, 2] > -heights / 2) & (targets[:, :, 2] < heights / 2)
    mask2 = (targets[:, :, 0] > depths - fl) & (targets[:, :, 0] < depths)
    mask3 = targets[:, :, 1] > -(widths / 2 + fw)
    mask4 = targets[:, :, 1] < -widths / 2
    mask5 = targets[:, :, 1] < (widths / 2 + fw)
    mask6 = targets[:, :, 1] > widths / 2
    mask7 = (targets[:, :, 0] <= depths - fl) & (targets[:, :, 0] > depths - fl - fw)
    mask8 = (targets[:, :, 0] <= depths - fl - fw) & (targets[:, :, 0] > depths - fl - fw - approach_dist)
    left = mask1 & mask2 & mask3 & mask4
    right = mask1 & mask2 & mask5 & mask6
    bottom = mask1 & mask3 & mask5 & mask7
    shifting = mask1 & mask3 & mask5 & mask8
    glob = left | right | bottom | shifting
    lr = (heights * fl * fw / (voxel**3)).reshape(-1)
    bv = (heights * (widths + 2 * fw) * fw / (voxel**3)).reshape(-1)
    sv = (heights * (widths + 2 * fw) * approach_dist / (voxel**3)).reshape(-1)
    volume = lr * 2 + bv + sv
    iou = glob.sum(axis=1) / (volume + 1e-6)
    return iou > thresh, iou


def scene_cloud(seed=0, n=6000):
    rng = np.random.default_rng(seed)
    table = np.stack([rng.uniform(-0.15, 0.15, n), rng.uniform(-0.15, 0.15, n), np.full(n, 0.5)], 1)
    box = np.stack([rng.uniform(-0.03, 0.03, n // 2), rng.uniform(-0.03, 0.03, n // 2),
                    rng.uniform(0.44, 0.5, n // 2)], 1)
    return np.concatenate([table, box])


@pytest.mark.parametrize("approach_dist", [0.05, 0.0])
def test_collision_equals_dense_formulas(approach_dist):
    scene = scene_cloud()
    det = ModelFreeCollisionDetector(scene, voxel_size=0.01)
    rng = np.random.default_rng(3)
    a = make_grasps(200, seed=4, spread=0.05)
    a[:, 13:16] = det.scene_points[rng.choice(len(det.scene_points), 200)] + rng.normal(0, 0.01, (200, 3))
    a = a.astype(np.float32).astype(np.float64)
    mask, ious = det.detect(a, approach_dist=approach_dist, collision_thresh=0.01, return_ious=True)
    ref_mask, ref_iou = dense_official(det.scene_points, a, 0.01, approach_dist, 0.01)
    np.testing.assert_array_equal(mask, ref_mask)
    np.testing.assert_allclose(ious[0], ref_iou, rtol=1e-12)
    assert 0 < mask.sum() < 200
    np.testing.assert_array_equal(dense_collision_mask(det.scene_points, a, approach_dist=approach_dist), ref_mask)
    assert np.array_equal(det.detect(GraspArray(a), approach_dist=approach_dist), mask)


def test_collision_free_grasp_in_open_space_and_empty_inputs():
    scene = scene_cloud(1)
    det = ModelFreeCollisionDetector(scene, voxel_size=0.01)
    a = make_grasps(3, seed=5)
    a[:, 13:16] = [[1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [0.0, 0.0, 0.47]]
    mask = det.detect(a)
    assert not mask[0] and not mask[1] and mask[2]  # the last sits inside the box
    assert det.detect(np.zeros((0, 17))).shape == (0,)
    assert ModelFreeCollisionDetector(np.zeros((0, 3))).detect(a).tolist() == [False] * 3


def dense_region_counts(scene, a, voxel, approach_dist, fw=0.01, fl=0.06):
    """Per-region IoUs [global, left, right, bottom, shifting] of the official dense formulas."""
    g = a.astype(np.float32)
    approach_dist = max(approach_dist, fw)
    T = g[:, 13:16]
    R = g[:, 4:13].reshape(-1, 3, 3)
    h, d, w = g[:, 2][:, None], g[:, 3][:, None], g[:, 1][:, None]
    t = np.matmul(scene[np.newaxis, :, :] - T[:, np.newaxis, :], R)
    m1 = (t[:, :, 2] > -h / 2) & (t[:, :, 2] < h / 2)
    m2 = (t[:, :, 0] > d - fl) & (t[:, :, 0] < d)
    m3 = t[:, :, 1] > -(w / 2 + fw)
    m4 = t[:, :, 1] < -w / 2
    m5 = t[:, :, 1] < (w / 2 + fw)
    m6 = t[:, :, 1] > w / 2
    m7 = (t[:, :, 0] <= d - fl) & (t[:, :, 0] > d - fl - fw)
    m8 = (t[:, :, 0] <= d - fl - fw) & (t[:, :, 0] > d - fl - fw - approach_dist)
    regions = [m1 & m2 & m3 & m4, m1 & m2 & m5 & m6, m1 & m3 & m5 & m7, m1 & m3 & m5 & m8]
    glob = regions[0] | regions[1] | regions[2] | regions[3]
    lr = (h * fl * fw / voxel**3).reshape(-1)
    bv = (h * (w + 2 * fw) * fw / voxel**3).reshape(-1)
    sv = (h * (w + 2 * fw) * approach_dist / voxel**3).reshape(-1)
    vols = [lr * 2 + bv + sv, lr, lr, bv, sv]
    return [m.sum(axis=1) / (v + 1e-6) for m, v in zip([glob] + regions, vols)]


@pytest.mark.parametrize("seed", [0, 1])
def test_collision_points_on_region_boundaries(seed):
    """Scene points placed on (and a hair either side of) every face of every region of
    the grasps: the pruned evaluation must count exactly what the dense formulas count."""
    rng = np.random.default_rng(seed)
    a = make_grasps(60, seed=seed + 10, spread=0.08)
    fw, fl, ad = 0.01, 0.06, 0.05
    pts = []
    for row in a.astype(np.float32).astype(np.float64):
        w, h, d = row[1], row[2], row[3]
        R, T = row[4:13].reshape(3, 3), row[13:16]
        xs = [d, d - fl, d - fl - fw, d - fl - fw - ad, d - 0.5 * fl, d - fl - 0.5 * fw]
        ys = [-(w / 2 + fw), -w / 2, w / 2, w / 2 + fw, 0.0, -(w / 2 + 0.5 * fw)]
        zs = [-h / 2, h / 2, 0.0]
        grid = np.array(np.meshgrid(xs, ys, zs, indexing="ij")).reshape(3, -1).T
        for eps in (0.0, 1e-9, -1e-9, 1e-7, -1e-7):
            local = grid + eps * rng.choice([-1.0, 0.0, 1.0], grid.shape)
            pts.append(local @ R.T + T)  # world point whose local coordinates are `local`
    scene = np.concatenate(pts)
    scene = scene[rng.permutation(len(scene))]
    det = ModelFreeCollisionDetector(scene, voxel_size=0.01, downsample=False)  # keep the points
    assert det.scene_points.shape[0] == scene.shape[0]
    for approach_dist in (0.05, 0.0):
        mask, ious = det.detect(a, approach_dist=approach_dist, collision_thresh=0.01, return_ious=True)
        ref = dense_region_counts(scene, a, 0.01, approach_dist)
        for k in range(5):
            np.testing.assert_array_equal(ious[k], ref[k])
        np.testing.assert_array_equal(mask, ref[0] > 0.01)
        assert ref[1].sum() > 0 and ref[4].sum() > 0
