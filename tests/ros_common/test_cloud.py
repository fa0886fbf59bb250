"""PointCloud2 <-> (N,3) float32 for every valid layout. No ROS graph."""

import numpy as np
import pytest

from ros_common.cloud import CloudLayoutError, cloud_to_xyz, cloud_to_xyz_with_count, xyz_to_cloud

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


def test_packed_cloud_roundtrip_drops_nan():
    pts = np.array([[0.1, 0.2, 0.3], [np.nan, 0, 0], [1, 2, 3]], dtype=np.float32)
    msg = xyz_to_cloud(pts, "camera_optical_frame")
    assert (msg.point_step, msg.row_step, msg.is_dense) == (12, 36, False)
    np.testing.assert_array_equal(cloud_to_xyz(msg), pts[[0, 2]])


@pytest.mark.parametrize("layout", [
    dict(), dict(big_endian=True, dtype=np.float64, organized=(3, 4), row_pad=8),
    dict(extra_fields=("rgb",), field_order=("rgb", "z", "x", "y"), point_pad=4),
], ids=["packed", "big-endian-f8", "scattered"])
def test_both_byte_orders_are_read_from_a_sample(layout):
    from ros_common.cloud import xyz_in_both_byte_orders
    pts = PTS.copy()
    pts[2] = np.nan
    msg = xyz_to_cloud(pts, "c", **layout)
    flagged, swapped = xyz_in_both_byte_orders(msg)
    np.testing.assert_array_equal(flagged, pts.astype(np.float64))     # NaN kept
    assert swapped.shape == (12, 3) and not np.array_equal(swapped[~np.isnan(pts).any(1)],
                                                           flagged[~np.isnan(pts).any(1)])
    few, _ = xyz_in_both_byte_orders(msg, max_points=4)
    assert 2 <= len(few) <= 6          # about max_points: whole rows and columns
    empty = xyz_in_both_byte_orders(xyz_to_cloud(np.empty((0, 3)), "c"))
    assert empty[0].shape == (0, 3) and empty[1].shape == (0, 3)
