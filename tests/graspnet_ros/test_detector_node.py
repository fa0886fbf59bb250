"""The detector node as a real process, fed by clouds and joint states this test publishes.

The node runs with `allow_random_weights:=true` and `num_point:=2048` to keep CPU time low:
random weights still exercise the whole path (conversion, FK at the cloud's stamp, crop in
world, network, decode, collision filter, NMS, top-K, world poses, both publications),
only the grasps mean nothing. The scene is synthetic: a table top at z = 0.20 and a box on
it, in world, seen from the observation pose, plus points outside the crop box; the test
publishes it in camera_optical_frame with a joint state at the cloud's own stamp.
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest
from launch_fixtures import REPO_ROOT, NodeProcess, group_members, wait_log, wait_ready

from ros_common.qos import best_effort, latched
from tests.graspnet_ros.best_grasp_checks import assert_well_formed

pytestmark = pytest.mark.ros

FAST = ["-p", "allow_random_weights:=true", "-p", "num_point:=2048", "-p", "rate_hz:=2.0",
        "-p", "device:=cpu"]
# This module feeds joint states, not TF: the cloud's pose by forward kinematics.


def detector_argv(*extra: str) -> list[str]:
    return ["-m", "graspnet_ros.detector_node", "--ros-args", "--params-file",
            str(REPO_ROOT / "config" / "graspnet_params.yaml"), *extra]


def synthetic_scene_world() -> np.ndarray:
    """Table top 0.40 x 0.40 m at z = 0.20, a 5 cm cube on it, and a floor below the crop."""
    g = np.arange(0.0, 0.40, 0.006)
    tx, ty = np.meshgrid(0.20 + g, -0.20 + g)
    table = np.stack([tx.ravel(), ty.ravel(), np.full(tx.size, 0.20)], axis=1)
    c = np.arange(0.0, 0.05, 0.003)
    cx, cy = np.meshgrid(0.42 + c, -0.025 + c)
    top = np.stack([cx.ravel(), cy.ravel(), np.full(cx.size, 0.25)], axis=1)
    cz = np.arange(0.20, 0.25, 0.003)
    sx, sz = np.meshgrid(0.42 + c, cz)
    side = np.stack([sx.ravel(), np.full(sx.size, -0.025), sz.ravel()], axis=1)
    floor = np.stack([tx.ravel()[::4], ty.ravel()[::4], np.zeros(tx.size)[::4]], axis=1)
    return np.concatenate([table, top, side, floor])


class Feeder:
    """Publishes joint states and clouds with matching stamps from the test's probe node."""

    def __init__(self, ros):
        from sensor_msgs.msg import JointState, PointCloud2

        from panda_description import PandaKinematics, load_robot_config
        from ros_common.transforms import transform_points

        self.ros = ros
        self.q = np.concatenate([load_robot_config().observation_q, [0.04, 0.04]])
        self.T_wc = PandaKinematics().camera_pose(self.q)
        self.cam_points = transform_points(synthetic_scene_world(), np.linalg.inv(self.T_wc))
        self.joint_pub = ros.publisher(JointState, "/joint_states")
        self.cloud_pub = ros.publisher(PointCloud2, "/camera/depth/points")
        ros.wait_matched(self.joint_pub)
        ros.wait_matched(self.cloud_pub)

    def now(self):
        return self.ros.node.get_clock().now().to_msg()

    def joints(self, stamp) -> None:
        from sensor_msgs.msg import JointState

        from panda_description import ALL_JOINTS
        msg = JointState(name=list(ALL_JOINTS), position=[float(v) for v in self.q])
        msg.header.stamp = stamp
        self.joint_pub.publish(msg)

    def cloud(self, stamp=None, points=None, frame="camera_optical_frame", with_joints=True,
              **layout):
        from ros_common.cloud import xyz_to_cloud
        stamp = stamp or self.now()
        if with_joints:
            self.joints(stamp)
            time.sleep(0.02)
        pts = self.cam_points if points is None else points
        msg = xyz_to_cloud(pts, frame, stamp, **layout)
        self.cloud_pub.publish(msg)
        return msg


def same_stamp(a, b) -> bool:
    return (a.sec, a.nanosec) == (b.sec, b.nanosec)


def until_best_grasp(ros, feed: Feeder, best, timeout_s=90.0, **cloud_kwargs):
    """Publishes a cloud every 0.5 s until a BestGrasp with one of their stamps arrives."""
    sent = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sent.append(feed.cloud(**cloud_kwargs).header.stamp)
        try:
            return best.wait(0.5, predicate=lambda m: any(same_stamp(m.pose.header.stamp, s)
                                                          for s in sent))
        except TimeoutError:
            pass
    raise TimeoutError(f"no BestGrasp for {len(sent)} published clouds")


def start_detector(ros, log_path, frame_source: str) -> NodeProcess:
    """A fast detector process with this frame source, once it is ready."""
    import os
    node = NodeProcess(f"detector_{frame_source}", detector_argv(*FAST, "-p", f"frame_source:={frame_source}"),
                       log_path, dict(os.environ)).start()
    wait_ready(node, ros, "/best_grasp", None, 120)
    wait_log(node, r"ready: ", 60)
    return node


def module_detector(ros, tmp_path_factory, frame_source: str):
    """One detector process for a test module (starting torch costs seconds of CPU)."""
    node = start_detector(ros, tmp_path_factory.mktemp(f"detector_{frame_source}") / "detector.log",
                          frame_source)
    try:
        yield node
    finally:
        node.stop()
        assert not group_members(node.pgid), "detector processes left behind"


@pytest.fixture(scope="module")
def detector(ros, tmp_path_factory):
    yield from module_detector(ros, tmp_path_factory, "fk")


@pytest.fixture(scope="module")
def feed(ros, detector):
    return Feeder(ros)


@pytest.fixture(scope="module")
def streams(ros, detector):
    from grasp_interfaces.msg import BestGrasp
    from visualization_msgs.msg import MarkerArray
    held = (ros.latest(BestGrasp, "/best_grasp", latched()),
            ros.latest(MarkerArray, "/grasp_poses", best_effort()))
    yield held
    for h in held:
        ros.node.destroy_subscription(h.subscription)


def test_best_grasp_for_a_synthetic_scene(ros, detector, feed, streams):
    from visualization_msgs.msg import Marker
    best, markers = streams
    msg = until_best_grasp(ros, feed, best)
    assert_well_formed(msg)
    k = len(msg.candidates)
    for c in msg.candidates:
        q = c.pose.orientation
        assert abs(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 - 1.0) < 1e-6
    arr = markers.wait(20, predicate=lambda m: m.markers and same_stamp(
        m.markers[0].header.stamp, msg.pose.header.stamp))
    assert arr.markers[0].action == Marker.DELETEALL
    assert len(arr.markers) == 1 + 2 * k
    assert {m.header.frame_id for m in arr.markers} == {"world"}
    assert [m.ns for m in arr.markers[1:3]] == ["gripper_best", "grasp_best"]
    wait_log(detector, r"cycle \d+: points in \d+ .* -> crop \d+; inference \d+ ms .*"
                       r"candidates \d+ -> collision-free \d+ \(of \d+ checked, best first\) "
                       r"-> NMS \d+ -> top-K \d+; top score")


def test_a_late_subscriber_gets_the_latest_best_grasp(ros, detector, feed, streams):
    from grasp_interfaces.msg import BestGrasp
    best, _ = streams
    if best.msg is None:
        until_best_grasp(ros, feed, best)
    late = ros.wait_for_message(BestGrasp, "/best_grasp", timeout_s=20, qos=latched())
    assert len(late.candidates) >= 1


def test_bad_clouds_are_reported_and_survived(ros, detector, feed, streams):
    best, _ = streams
    nan = np.full((100, 3), np.nan, np.float32)
    cases = [
        (r"no grasp for the cloud .*the cloud is empty",
         dict(points=np.empty((0, 3), np.float32))),
        (r"no grasp for the cloud .*no finite points \(all 100 are NaN/Inf\)",
         dict(points=nan, organized=(10, 10))),
        (r"unknown frame 'mystery_frame'", dict(frame="mystery_frame")),
        (r"no joint state within 0\.05 s of its stamp \(stamp \d+\.\d+ s is \d+\.\d+ s after the newest",
         dict(with_joints=False)),
    ]
    for pattern, kwargs in cases:
        wait_log(detector, pattern, 60, action=lambda: feed.cloud(**kwargs))
    # A valid cloud with extra fields, padding, float64 big-endian still gives grasps.
    before = best.count
    msg = until_best_grasp(ros, feed, best, dtype=np.float64, big_endian=True,
                           extra_fields=("rgb", "intensity"), point_pad=6,
                           field_order=("intensity", "z", "rgb", "y", "x"))
    assert best.count > before and len(msg.candidates) >= 1
    assert detector.running()


def test_implausible_clouds_are_refused_and_the_latched_grasp_stays(ros, detector, feed, streams):
    """A cloud whose is_bigendian flag lies and one 50 m away: refused with the reason in the
    log, no new BestGrasp, and a late subscriber still gets the last good one."""
    from grasp_interfaces.msg import BestGrasp
    best, _ = streams
    until_best_grasp(ros, feed, best)
    time.sleep(1.5)        # cycles on clouds already sent are over
    before, last = best.count, best.msg.pose.header.stamp

    def lying_cloud():
        from ros_common.cloud import xyz_to_cloud
        s = feed.now()
        feed.joints(s)
        time.sleep(0.02)
        msg = xyz_to_cloud(feed.cam_points, "camera_optical_frame", s)
        msg.is_bigendian = True            # the data are little-endian
        feed.cloud_pub.publish(msg)

    wait_log(detector, r"cloud stamped \d+\.\d+ refused: it claims big-endian but its "
                       r"coordinates read as little-endian are plausible .*the is_bigendian "
                       r"flag is wrong; not run, nothing published", 60, action=lying_cloud)
    wait_log(detector, r"cloud stamped \d+\.\d+ refused: 100% of its points lie beyond 3\.0 m "
                       r"from the camera \(max 5\d\.\d m\).*a wrong unit or a broken driver\?",
             60, action=lambda: feed.cloud(points=feed.cam_points + [0.0, 0.0, 50.0]))
    for _ in range(3):                     # more of both, each given time for a cycle
        lying_cloud()
        time.sleep(0.6)
        feed.cloud(points=feed.cam_points + [0.0, 0.0, 50.0])
        time.sleep(0.6)
    assert best.count == before and same_stamp(best.msg.pose.header.stamp, last)
    late = ros.wait_for_message(BestGrasp, "/best_grasp", timeout_s=20, qos=latched())
    assert same_stamp(late.pose.header.stamp, last)
    # a plausible cloud is processed again
    until_best_grasp(ros, feed, best)
    wait_log(detector, r"is plausible: clouds are processed again \(\d+ refused so far\)", 20)
    assert detector.running()


def test_parameters_are_described_and_live_ones_apply_from_the_next_cycle(ros, detector, feed,
                                                                         streams):
    from tests.support.param_services import describe, get, set_one
    best, _ = streams
    node = "graspnet_detector"
    d = describe(ros, node, "rate_hz", "top_k", "num_point", "collision_model", "crop_z_min")
    assert "[Hz]" in d["rate_hz"].description and not d["rate_hz"].read_only
    assert d["rate_hz"].floating_point_range[0].from_value == 0.0
    assert d["rate_hz"].additional_constraints == "> 0.0"
    assert d["top_k"].integer_range[0].from_value == 1 and not d["top_k"].read_only
    assert d["num_point"].read_only and d["num_point"].integer_range[0].from_value == 2048
    assert d["collision_model"].additional_constraints == "one of panda, graspnet"
    assert not d["crop_z_min"].read_only and "[m]" in d["crop_z_min"].description
    read_only = set_one(ros, node, "num_point", 4096)
    assert not read_only.successful and "num_point" in read_only.reason
    for name, value in (("top_k", 0), ("top_k", "abc"), ("crop_z_max", 0.1)):
        bad = set_one(ros, node, name, value)
        assert not bad.successful and bad.reason, (name, value)
    assert get(ros, node, "top_k", "crop_z_max") == {"top_k": 10, "crop_z_max": 0.6}
    rate = set_one(ros, node, "rate_hz", 3)          # an integer, as `ros2 param set` sends it
    assert rate.successful and get(ros, node, "rate_hz")["rate_hz"] == 3.0
    try:
        assert set_one(ros, node, "top_k", 3).successful
        assert len(until_best_grasp(ros, feed, best).candidates) == 3
    finally:
        set_one(ros, node, "top_k", 10)
        set_one(ros, node, "rate_hz", 2.0)


def test_invalid_parameter_exits_naming_it(tmp_path):
    # after the parameter file, a -p of another type than the file's (num_point:=2.5, int in
    # the file) must reach the validation too, not be dropped by rcl's merge
    out = subprocess.run([sys.executable, *detector_argv(*FAST, "-p", "top_k:=0",
                                                         "-p", "crop_z_max:=0.1",
                                                         "-p", "num_point:=2.5",
                                                         "-p", "rate_hz:=1")],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stdout + out.stderr
    text = out.stdout + out.stderr
    assert "invalid parameter top_k: must be >= 1" in text
    assert "invalid parameter crop_z_max" in text
    assert "invalid parameter num_point: must be an integer, got 2.5" in text
    assert "rate_hz" not in text
    out = subprocess.run([sys.executable, *detector_argv(*FAST, "-p", "top_k:=abc")],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "invalid parameter top_k: must be an integer, got 'abc'" in out.stdout + out.stderr


def test_missing_checkpoint_stops_the_node_and_says_what_to_do():
    out = subprocess.run([sys.executable, *detector_argv(
        "-p", "checkpoint_path:=/nonexistent/graspnet.tar", "-p", "device:=cpu")],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=180)
    text = out.stdout + out.stderr
    assert out.returncode == 1, text
    assert "GraspNet checkpoint not found" in text and "/nonexistent/graspnet.tar" in text
    assert "allow_random_weights:=true" in text and "RANDOM WEIGHTS" not in text


def test_incompatible_checkpoint_stops_the_node_even_with_random_weights_allowed(tmp_path):
    import torch
    bad = tmp_path / "bad.tar"
    torch.save({"model_state_dict": {"not_a_graspnet_tensor": torch.zeros(3)}}, bad)
    out = subprocess.run([sys.executable, *detector_argv(
        "-p", f"checkpoint_path:={bad}", "-p", "allow_random_weights:=true",
        "-p", "device:=cpu")], cwd=REPO_ROOT, capture_output=True, text=True, timeout=180)
    text = out.stdout + out.stderr
    assert out.returncode == 1, text
    assert "could not be loaded" in text and "not_a_graspnet_tensor" in text


def test_the_detector_says_when_its_inputs_stop_and_when_they_return(ros, detector, feed):
    from graspnet_ros.detector_node import INPUT_SILENCE_S

    def log_since(offset: int, pattern: str, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if pattern in detector.log_path.read_text(errors="replace")[offset:]:
                return True
            time.sleep(0.2)
        return False

    # Both inputs fresh first: the silence must begin after the log offset, not during an
    # earlier test whose feeding stopped a few seconds ago.
    feed.cloud()
    time.sleep(0.5)
    offset = len(detector.log_path.read_text(errors="replace"))
    assert log_since(offset, "no cloud on /camera/depth/points for", INPUT_SILENCE_S + 4.0), detector.log_tail()
    assert log_since(offset, "no joint state on /joint_states for", 2.0), detector.log_tail()
    offset = len(detector.log_path.read_text(errors="replace"))
    feed.cloud()
    assert log_since(offset, "clouds arrive on /camera/depth/points again", 5.0), detector.log_tail()
