"""PointCloud2 -> (N,3) float32 for every valid layout; transforms; the crop box. No ROS graph."""

import numpy as np
import pytest

from ros_common.cloud import CloudLayoutError, cloud_to_xyz, cloud_to_xyz_with_count, xyz_to_cloud
from graspnet_ros.pointcloud import crop_box_mask
from ros_common.transforms import invert_transform, transform_points

RNG = np.random.default_rng(7)
PTS = RNG.uniform(-1.0, 1.0, size=(12, 3)).astype(np.float32)


@pytest.mark.parametrize("layout", [
    dict(),
    dict(organized=(3, 4)),
    dict(organized=(3, 4), row_pad=5),
    dict(extra_fields=("rgb", "intensity"), point_pad=3),
    dict(extra_fields=("rgb",), field_order=("rgb", "z", "x", "y"), point_pad=4, row_pad=2,
         organized=(2, 6)),
    dict(dtype=np.float64),
    dict(dtype=np.float64, big_endian=True, organized=(4, 3), row_pad=8),
    dict(big_endian=True, extra_fields=("intensity",), point_pad=2),
], ids=lambda d: ",".join(f"{k}={v}" for k, v in d.items()) or "packed")
def test_every_layout_reads_back(layout):
    msg = xyz_to_cloud(PTS, "camera_optical_frame", **layout)
    got = cloud_to_xyz(msg)
    assert got.dtype == np.float32 and got.shape == (12, 3)
    np.testing.assert_array_equal(got, PTS)


def test_non_finite_points_are_dropped_and_counted():
    pts = PTS.copy()
    pts[1, 0] = np.nan
    pts[4, 2] = np.inf
    pts[7, 1] = -np.inf
    got, n = cloud_to_xyz_with_count(xyz_to_cloud(pts, "c", organized=(3, 4)))
    assert n == 12 and got.shape == (9, 3)
    np.testing.assert_array_equal(got, np.delete(PTS, [1, 4, 7], axis=0))
    all_nan = np.full((5, 3), np.nan, np.float32)
    assert cloud_to_xyz(xyz_to_cloud(all_nan, "c")).shape == (0, 3)


def test_empty_cloud():
    msg = xyz_to_cloud(np.empty((0, 3)), "c")
    got, n = cloud_to_xyz_with_count(msg)
    assert got.shape == (0, 3) and n == 0
    from sensor_msgs.msg import PointCloud2
    assert cloud_to_xyz(PointCloud2()).shape == (0, 3)  # no fields at all, zero points


def test_last_row_without_trailing_padding():
    msg = xyz_to_cloud(PTS, "c", organized=(3, 4), row_pad=4)
    msg.data = bytes(msg.data)[:-4]
    np.testing.assert_array_equal(cloud_to_xyz(msg), PTS)


@pytest.mark.parametrize("breakage, words", [
    (lambda m: setattr(m, "fields", [f for f in m.fields if f.name != "z"]), "no field z"),
    (lambda m: setattr(m, "data", bytes(m.data)[:-1]), "bytes"),
    (lambda m: setattr(m, "point_step", 8), "point_step"),
    (lambda m: setattr(m, "row_step", m.row_step - 1), "row_step"),
    (lambda m: setattr(m.fields[0], "datatype", 42), "datatype"),
])
def test_invalid_layouts_are_reported(breakage, words):
    msg = xyz_to_cloud(PTS, "c")
    breakage(msg)
    with pytest.raises(CloudLayoutError, match=words):
        cloud_to_xyz(msg)


def test_transform_points_and_inverse():
    from scipy.spatial.transform import Rotation
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    T[:3, 3] = [0.4, -0.2, 0.7]
    out = transform_points(PTS, T)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, PTS @ T[:3, :3].T + T[:3, 3], atol=1e-6)
    np.testing.assert_allclose(transform_points(out, invert_transform(T)), PTS, atol=1e-6)
    np.testing.assert_allclose(invert_transform(T) @ T, np.eye(4), atol=1e-12)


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
