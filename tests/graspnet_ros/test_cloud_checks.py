"""Cloud plausibility before detection: byte order, working range, table plane. No ROS graph."""

import numpy as np
import pytest

from graspnet_ros.cloud_checks import (
    byte_order_finding,
    plausible_share,
    range_check,
    support_plane_finding,
)
from graspnet_ros.detector_params import DetectorParams
from graspnet_ros.pipeline import GraspPipeline
from ros_common.cloud import xyz_in_both_byte_orders, xyz_to_cloud
from tests.graspnet_ros.test_detector_pipeline import T_WC, FakeDetector, scene_in_camera_frame

RNG = np.random.default_rng(3)
SCENE = np.column_stack([RNG.uniform(-0.4, 0.4, (5000, 2)), RNG.uniform(0.3, 1.2, 5000)])


def lying(points, **layout):
    """A cloud written in one byte order whose is_bigendian flag claims the other."""
    msg = xyz_to_cloud(points, "camera_optical_frame", **layout)
    msg.is_bigendian = not msg.is_bigendian
    return msg


@pytest.mark.parametrize("layout", [dict(), dict(big_endian=True), dict(dtype=np.float64),
                                    dict(organized=(50, 100), extra_fields=("rgb",), point_pad=16)])
def test_a_true_byte_order_flag_passes_and_a_wrong_one_is_named(layout):
    pts = SCENE.copy()
    pts[::3] = np.nan                       # an organized cloud's invalid depth
    msg = xyz_to_cloud(pts, "camera_optical_frame", **layout)
    assert byte_order_finding(*xyz_in_both_byte_orders(msg), msg.is_bigendian) is None
    bad = lying(pts, **layout)
    f = byte_order_finding(*xyz_in_both_byte_orders(bad), bad.is_bigendian)
    assert f is not None and f.refuse and f.key == "byte_order"
    claim, other = ("big", "little") if bad.is_bigendian else ("little", "big")
    assert f"claims {claim}-endian but its coordinates read as {other}-endian are plausible" in f.text
    assert "the is_bigendian flag is wrong" in f.text


def test_plausible_share_rejects_what_a_wrong_byte_order_makes():
    assert plausible_share(np.array([0.0, 0.5, -2.0, 99.0])) == 1.0
    assert plausible_share(np.array([1e30, 1e-40, np.nan, np.inf, 150.0])) == 0.0
    assert plausible_share(np.empty(0)) == 0.0
    # NaN points of a true little-endian cloud read big-endian are denormals: not plausible
    nan_swapped = np.frombuffer(np.full(4, np.nan, "<f4").tobytes(), ">f4")
    assert plausible_share(nan_swapped) == 0.0


def test_a_mostly_empty_cloud_with_a_true_flag_passes():
    pts = np.full((10000, 3), np.nan)
    pts[:200] = SCENE[:200]                # 2 % valid
    msg = xyz_to_cloud(pts, "c", organized=(100, 100))
    assert byte_order_finding(*xyz_in_both_byte_orders(msg), False) is None


def test_the_sample_of_a_large_organized_cloud_is_small_and_even():
    pts = np.zeros((720 * 1280, 3), np.float32)
    pts[:, 2] = np.arange(len(pts))
    a, b = xyz_in_both_byte_orders(xyz_to_cloud(pts, "c", organized=(720, 1280)), max_points=20000)
    assert 15000 <= len(a) <= 20000 and a.shape == b.shape
    assert a[:, 2].min() == 0 and a[:, 2].max() > 0.95 * len(pts)


def test_points_beyond_the_working_range_refuse_the_cloud():
    far = SCENE.copy()
    far[: len(far) * 62 // 100, 2] += 50.0
    rc = range_check(far, 0.05, 3.0, 0.10)
    assert rc.finding is not None and rc.finding.refuse and rc.far == 3100 and rc.near == 0
    assert rc.finding.text.startswith("62% of its points lie beyond 3.0 m from the camera (max 51.")
    assert "a wrong unit or a broken driver?" in rc.finding.text
    mm = range_check(SCENE * 1000.0, 0.05, 3.0, 0.10)   # millimetres read as metres
    assert mm.finding is not None and "100% of its points" in mm.finding.text
    near = range_check(SCENE * 0.01, 0.05, 3.0, 0.10)
    assert near.finding is not None and "nearer than 0.05 m" in near.finding.text


def test_a_few_points_out_of_range_are_dropped_and_zeros_are_no_return():
    pts = SCENE.copy()
    pts[:100, 2] = 7.0                      # 2 %: dropped, not refused
    pts[100:3000] = 0.0                     # (0, 0, 0): no return, never a reason to refuse
    rc = range_check(pts, 0.05, 3.0, 0.10)
    assert rc.finding is None and (rc.far, rc.near, rc.zero) == (100, 0, 2900)
    assert rc.keep.sum() == len(pts) - 3000
    assert range_check(np.zeros((10, 3)), 0.05, 3.0, 0.1).finding is None
    # from an optical centre elsewhere (a cloud in another frame)
    moved = range_check(SCENE + [0.0, 0.0, 60.0], 0.05, 3.0, 0.1, origin=[0.0, 0.0, 60.0])
    assert moved.finding is None and moved.keep.all()


def test_a_crop_without_the_table_plane_is_warned_about():
    table = np.concatenate([np.full(500, 0.20), RNG.uniform(0.21, 0.3, 500)])
    assert support_plane_finding(table, 0.20, 0.01) is None
    f = support_plane_finding(table, 0.35, 0.01)
    assert f is not None and not f.refuse
    assert "no points within 10 mm of the table plane z=0.35 in the crop" in f.text
    assert "is world_frame/support_z right?" in f.text
    assert support_plane_finding(table, 0.35, 0.0) is None       # 0: no check


def test_the_pipeline_refuses_far_clouds_and_warns_about_a_missing_table():
    det = FakeDetector()
    cam, _ = scene_in_camera_frame()
    far = cam + [0.0, 0.0, 50.0]
    res = GraspPipeline(DetectorParams(), det).process(far, len(far), T_WC, T_WC)
    assert res.refused and not res.ok and res.reason_key == "range" and det.inputs == []
    assert "beyond 3.0 m from the camera" in res.reason
    # the same scene in world: its range is measured from the camera, not world's origin
    world = cam @ T_WC[:3, :3].T + T_WC[:3, 3]
    res = GraspPipeline(DetectorParams(), det).process(world, len(world), np.eye(4), T_WC)
    assert res.ok and not res.refused and res.warnings == []   # its crop holds z = 0.20
    # a support plane where the crop (z 0.20 .. 0.30) has no points: warned, still run
    res = GraspPipeline(DetectorParams(support_z=0.5), det).process(cam, len(cam), T_WC, T_WC)
    assert [w.key for w in res.warnings] == ["support_plane"] and res.ok and not res.refused


def test_a_refused_cycle_says_so_in_the_diagnostic_line():
    cam, _ = scene_in_camera_frame()
    res = GraspPipeline(DetectorParams(), FakeDetector()).process(cam * 1000.0, len(cam), T_WC, T_WC)
    assert "points in 700 (finite 700): refused (range), not run" in res.diagnostic()
    few = cam.copy()
    few[:10] = 0.0
    res = GraspPipeline(DetectorParams(), FakeDetector()).process(few, len(few), T_WC, T_WC)
    assert "(finite 700, 0 out of range and 10 at (0, 0, 0) dropped) -> crop" in res.diagnostic()
