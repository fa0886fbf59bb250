"""Scene file -> Dataset round trip, camera-frame label re-indexing, collate."""

import numpy as np
import torch

from graspnet_train.dataset import GraspViewDataset, camera_label_index, collate, scene_files
from graspnet_train.labels import template_rotations
from graspnet_train.scenes import TOLERANCE_UNIT, WIDTH_UNIT

R = template_rotations()


def test_identity_camera_keeps_the_template_grid():
    vmap, amap = camera_label_index(np.eye(3))
    assert (vmap == np.arange(300)[:, None]).all() and (amap == np.arange(12)[None]).all()


def test_reindexed_labels_name_the_same_world_grasp():
    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    R_wc = Rotation.random(random_state=rng).as_matrix()
    vmap, amap = camera_label_index(R_wc)
    for j, k in rng.integers(0, [300, 12], size=(50, 2)):
        cam_in_world = R_wc @ R[j, k]
        world = R[vmap[j, k], amap[j, k]]
        # same approach (within the template spacing) and same closing axis up to sign
        assert cam_in_world[:, 0] @ world[:, 0] > np.cos(np.radians(12))
        assert abs(cam_in_world[:, 1] @ world[:, 1]) > np.cos(np.radians(20))


def test_round_trip_through_the_dataset(small_scene_dir):
    root, data = small_scene_dir
    files = scene_files(root, "train")
    ds = GraspViewDataset(files, num_point=5000, seed=0)
    assert len(ds) == len(data.views)
    item = ds[0]
    assert item["point_clouds"].shape == (5000, 3) and item["point_clouds"].dtype == torch.float32
    assert set(item["objectness_label"].unique().tolist()) <= {0, 1}
    # every sampled point is one of the view's stored cloud points (no zero padding)
    cloud = data.views[0]["cloud"]
    from scipy.spatial import cKDTree

    d, _ = cKDTree(cloud).query(item["point_clouds"].numpy())
    assert d.max() < 1e-6
    # grasp points back to world are a subset of the labelled points, labels re-indexed
    T = data.views[0]["T_wc"]
    gp_w = item["grasp_points"].numpy() @ T[:3, :3].T + T[:3, 3]
    dd, idx = cKDTree(data.labels.points).query(gp_w)
    assert len(idx) > 0 and dd.max() < 1e-5
    vmap, amap = camera_label_index(T[:3, :3])
    lvl = data.labels.level[idx][:, vmap, amap]
    np.testing.assert_array_equal(item["grasp_level"].numpy(), lvl)
    w = data.labels.width[idx][:, vmap, amap]
    np.testing.assert_allclose(item["grasp_width"].numpy() * WIDTH_UNIT, w, atol=WIDTH_UNIT / 2 + 1e-7)
    tol = data.labels.tolerance[idx][:, vmap, amap]
    np.testing.assert_allclose(item["grasp_tolerance"].numpy() * TOLERANCE_UNIT, tol, atol=TOLERANCE_UNIT / 2 + 1e-7)
    # same epoch + index -> same sample; another epoch -> another sample
    np.testing.assert_array_equal(ds[0]["point_clouds"].numpy(), item["point_clouds"].numpy())
    ds.set_epoch(1)
    assert not np.array_equal(ds[0]["point_clouds"].numpy(), item["point_clouds"].numpy())
    batch = collate([ds[0], ds[1]])
    assert batch["point_clouds"].shape == (2, 5000, 3) and len(batch["grasp_level"]) == 2
