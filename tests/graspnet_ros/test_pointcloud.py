"""The detector's world-frame crop box."""

import numpy as np

from graspnet_ros.pointcloud import crop_box_mask
from ros_common.transforms import transform_points


def test_crop_box_keeps_bounds_and_rejects_outside():
    pts = np.array([[0.0, 0.0, 0.2], [-0.10, -0.35, 0.19], [0.80, 0.35, 0.60],
                    [0.81, 0.0, 0.3], [0.0, 0.0, 0.189], [0.0, -0.36, 0.3]], np.float64)  # float64: bounds exact
    mask = crop_box_mask(pts, (-0.10, -0.35, 0.19), (0.80, 0.35, 0.60))
    assert mask.tolist() == [True, True, True, False, False, False]


def test_crop_box_mask_through_a_transform_equals_cropping_the_moved_cloud():
    from scipy.spatial.transform import Rotation
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [3.1, 0.05, -0.2]).as_matrix()
    T[:3, 3] = [0.385, 0.0, 0.55]
    pts = np.random.default_rng(3).uniform(-0.5, 0.5, size=(5000, 3)).astype(np.float32)
    lo, hi = (-0.10, -0.35, 0.19), (0.80, 0.35, 0.60)
    direct = crop_box_mask(transform_points(pts, T), lo, hi)
    assert 0 < direct.sum() < len(pts)
    np.testing.assert_array_equal(crop_box_mask(pts, lo, hi, T=T), direct)
