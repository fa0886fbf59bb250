"""The detector with `frame_source:=tf`: the cloud's pose from /tf and /tf_static at its stamp.

No simulator: this test publishes the clouds (test_detector_node's Feeder) and a TF tree
computed by PandaKinematics at the observation pose, world -> panda_link0 (static),
panda_link0 -> panda_hand (dynamic, samples around each cloud's stamp), panda_hand ->
camera_optical_frame (static, the camera mount). The same cloud then gives the same top
grasp as forward kinematics of the joint state (`frame_source:=fk`). A missing or stale
transform skips the cloud with the TF buffer's own reason in the log; the node recovers when
the transforms arrive.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from launch_fixtures import wait_log

from ros_common.qos import latched
from ros_common.stamps import ns_from_stamp, stamp_from_ns
from ros_common.tf_buffer import tq_from_matrix
from ros_common.tf_listener import tf_qos
from tests.graspnet_ros.test_detector_node import FAST, Feeder, detector_argv, module_detector, same_stamp

pytestmark = pytest.mark.ros

MS = 10**6


def transform(parent: str, child: str, T: np.ndarray, stamp_ns: int):
    from ros_common.tf_listener import transform_msg

    return transform_msg(parent, child, *tq_from_matrix(T, child), stamp_from_ns(stamp_ns))


class TfFeeder(Feeder):
    """Feeder that also publishes the robot's TF at the observation pose."""

    def __init__(self, ros):
        # Feeder's attributes without its wait for a /joint_states subscriber: a detector in
        # tf mode has none (test_tf_and_fk... waits for the fk detector's).
        from sensor_msgs.msg import JointState, PointCloud2
        from tf2_msgs.msg import TFMessage

        from panda_description import PandaKinematics, load_robot_config
        from ros_common.transforms import transform_points
        from tests.graspnet_ros.test_detector_node import synthetic_scene_world

        self.ros = ros
        kin = PandaKinematics()
        self.q = np.concatenate([load_robot_config().observation_q, [0.04, 0.04]])
        self.T_wc = kin.camera_pose(self.q)
        self.cam_points = transform_points(synthetic_scene_world(), np.linalg.inv(self.T_wc))
        self.joint_pub = ros.publisher(JointState, "/joint_states")
        self.cloud_pub = ros.publisher(PointCloud2, "/camera/depth/points")
        ros.wait_matched(self.cloud_pub)
        self.TFMessage = TFMessage
        self.T_base_hand = kin.fk(self.q, "panda_hand")
        self.camera_mount = load_robot_config().camera_mount
        self.tf_pub = ros.publisher(TFMessage, "/tf", tf_qos())
        self.static_pub = ros.publisher(TFMessage, "/tf_static", latched())

    def statics(self) -> None:
        self.static_pub.publish(self.TFMessage(transforms=[
            transform("world", "panda_link0", np.eye(4), 0),
            transform("panda_hand", "camera_optical_frame", self.camera_mount, 0)]))

    def hand(self, *stamps_ns: int) -> None:
        self.tf_pub.publish(self.TFMessage(transforms=[
            transform("panda_link0", "panda_hand", self.T_base_hand, s) for s in stamps_ns]))

    def cloud_with_tf(self, offsets_ms=(-10, 0, 10)):
        """A cloud with /tf samples of the hand around (and at) its stamp, sent first."""
        stamp = self.now()
        t = ns_from_stamp(stamp)
        self.hand(*(t + o * MS for o in offsets_ms))
        time.sleep(0.05)
        return self.cloud(stamp=stamp, with_joints=False)


def until_best(best, send, timeout_s: float = 90.0):
    """Calls send() (-> the cloud message) every 0.5 s until a BestGrasp with one of their
    stamps arrives."""
    sent = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sent.append(send().header.stamp)
        try:
            return best.wait(0.5, predicate=lambda m: any(same_stamp(m.pose.header.stamp, s)
                                                          for s in sent))
        except TimeoutError:
            pass
    raise TimeoutError(f"no BestGrasp for {len(sent)} published clouds")


@pytest.fixture(scope="module")
def tf_detector(ros, tmp_path_factory):
    yield from module_detector(ros, tmp_path_factory, "tf")


@pytest.fixture(scope="module")
def feed(ros, tf_detector):
    return TfFeeder(ros)


@pytest.fixture(scope="module")
def best(ros, tf_detector):
    from grasp_interfaces.msg import BestGrasp
    held = ros.latest(BestGrasp, "/best_grasp", latched())
    yield held
    ros.node.destroy_subscription(held.subscription)


def test_missing_tf_is_reported_and_the_detector_recovers_when_it_arrives(ros, tf_detector, feed, best):
    assert "/tf + /tf_static" in wait_log(tf_detector, r"ready: ")
    # No TF at all: the buffer knows no frame.
    wait_log(tf_detector, r"skipping the cloud stamped \d+\.\d+ \(frame 'camera_optical_frame'\): TF cannot "
             r"give its pose in 'world': cannot transform 'camera_optical_frame' into 'world': frame "
             r"'world' is unknown \(0 frames known\)", 60, action=lambda: feed.cloud(with_joints=False))
    # The static links alone: the camera hangs from panda_hand, which nothing connects to world.
    feed.statics()
    wait_log(tf_detector, r"TF cannot give its pose in 'world': .*different trees", 60,
             action=lambda: feed.cloud(with_joints=False))
    # The hand's samples are 2 s older than the clouds: no extrapolation.
    wait_log(tf_detector, r"TF cannot give its pose in 'world': .*link 'panda_link0' -> 'panda_hand' "
             r"would extrapolate \d+\.\d+ ms into the future", 60,
             action=lambda: feed.cloud_with_tf(offsets_ms=(-2000,)))
    assert best.msg is None and tf_detector.running()
    # TF at the clouds' stamps: grasps again.
    msg = until_best(best, feed.cloud_with_tf)
    assert msg.pose.header.frame_id == "world" and len(msg.candidates) >= 1
    wait_log(tf_detector, r"TF gives the pose of 'camera_optical_frame' in 'world' again")


def rows_of(msg) -> np.ndarray:
    """(K, 9): score, width, depth, position, orientation (w >= 0) of every candidate."""
    out = []
    for c in msg.candidates:
        p, o = c.pose.position, c.pose.orientation
        q = np.array([o.x, o.y, o.z, o.w])
        out.append([c.score, c.width, c.depth, p.x, p.y, p.z, *(q if q[3] >= 0 else -q)])
    return np.array(out)


def test_tf_and_fk_give_the_same_grasps_for_the_same_cloud(ros, launch, tf_detector, feed, best):
    feed.statics()
    from_tf = until_best(best, feed.cloud_with_tf)
    tf_detector.stop()          # one detector at a time on /best_grasp (and on the CPU)
    launch("detector_fk", detector_argv(*FAST, "-p", "frame_source:=fk"), ready_topic="/best_grasp",
           timeout_s=120)
    ros.wait_matched(feed.joint_pub)
    ros.wait_matched(feed.cloud_pub)
    from_fk = until_best(best, lambda: feed.cloud())          # joint state at each cloud's stamp
    assert from_fk.pose.header.frame_id == from_tf.pose.header.frame_id == "world"
    a, b = rows_of(from_tf), rows_of(from_fk)
    assert a.shape == b.shape and len(a) >= 1
    np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-6)
