"""The sim's TF tree and robot_description: panda_sim.robot_tf without ROS, then the node as a real process."""

import threading
import time
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from panda_description import ALL_JOINTS, CAMERA_FRAME, WORLD_FRAME
from panda_description.urdf import CAMERA_LINK, robot_description
from panda_sim.robot_tf import RobotTf
from ros_common.tf_buffer import TfBuffer, matrix_from_tq
from tests.panda_sim.test_sim_node import start_sim

STATIC_CHILDREN = {"panda_link0": "world", "panda_link8": "panda_link7", "panda_hand": "panda_link8",
                   "panda_grasptarget": "panda_hand", CAMERA_LINK: "panda_hand", CAMERA_FRAME: CAMERA_LINK}
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE100 = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)   # tf2's /tf reader
MOVING_CHILDREN = {**{f"panda_link{i}": f"panda_link{i - 1}" for i in range(1, 8)},
                   "panda_leftfinger": "panda_hand", "panda_rightfinger": "panda_hand"}


def rot_err(A: np.ndarray, B: np.ndarray) -> float:
    return float(Rotation.from_matrix(A[:3, :3].T @ B[:3, :3]).magnitude())


def body_frames(model) -> list[str]:
    return [f.name for f in model.frames if f.type == pin.FrameType.BODY]


# ---------------------------------------------------------------------- plain module

@pytest.fixture(scope="module")
def robot_tf():
    return RobotTf(robot_description())


def buffer_at(robot_tf: RobotTf, q, stamp_ns=5) -> TfBuffer:
    buf = TfBuffer()
    for s in robot_tf.static():
        buf.set_transform(s.parent, s.child, s.matrix(), 0, static=True)
    for s in robot_tf.moving(ALL_JOINTS, list(q)):
        buf.set_transform(s.parent, s.child, s.matrix(), stamp_ns)
    return buf


def test_static_and_moving_links_are_the_urdf_joints(robot_tf):
    assert robot_tf.root == WORLD_FRAME
    assert {s.child: s.parent for s in robot_tf.static()} == STATIC_CHILDREN
    assert robot_tf.moving_joint_names == ALL_JOINTS
    assert {s.child: s.parent for s in robot_tf.moving(ALL_JOINTS, [0.1] * 9)} == MOVING_CHILDREN
    assert set(robot_tf.links) == set(STATIC_CHILDREN) | set(MOVING_CHILDREN) | {WORLD_FRAME}


def test_tree_gives_the_executors_fk_for_every_link(robot_tf, kin):
    np.random.seed(4)
    for _ in range(20):
        q = pin.randomConfiguration(kin.model)
        buf = buffer_at(robot_tf, q)
        for name in body_frames(kin.model):
            np.testing.assert_allclose(buf.lookup(WORLD_FRAME, name, 5), kin.fk(q, name), atol=1e-12, err_msg=name)
        np.testing.assert_allclose(buf.lookup(WORLD_FRAME, CAMERA_FRAME, 5), kin.camera_pose(q), atol=1e-12)


def test_missing_joint_is_named_and_a_mimic_fills_in(robot_tf, kin):
    with pytest.raises(KeyError, match="panda_joint3"):
        robot_tf.moving([n for n in ALL_JOINTS if n != "panda_joint3"], [0.0] * 8)
    # panda_finger_joint2 mimics panda_finger_joint1 in panda.urdf
    links = {s.child: s for s in robot_tf.moving(ALL_JOINTS[:8], [0.0] * 7 + [0.03])}
    q = np.r_[np.zeros(7), 0.03, 0.03]
    np.testing.assert_allclose(links["panda_rightfinger"].matrix(),
                               np.linalg.inv(kin.fk(q, "panda_hand")) @ kin.fk(q, "panda_rightfinger"), atol=1e-12)


def test_unsupported_joint_types_and_two_roots_are_refused():
    text = '<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="floating">' \
           '<parent link="a"/><child link="b"/></joint></robot>'
    with pytest.raises(ValueError, match="floating"):
        RobotTf(text)
    with pytest.raises(ValueError, match="one root"):
        RobotTf('<robot name="r"><link name="a"/><link name="b"/></robot>')


# ---------------------------------------------------------------------- the node

def key_of(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Log:
    """Every message of a topic, in arrival order."""

    def __init__(self, ros, msg_type, topic, qos):
        self.msgs, self.cond = [], threading.Condition()
        self.sub = ros.node.create_subscription(msg_type, topic, self._cb, qos)

    def _cb(self, m):
        with self.cond:
            self.msgs.append(m)
            self.cond.notify_all()

    def wait_for(self, pred, timeout_s=60.0):
        with self.cond:
            assert self.cond.wait_for(lambda: pred(self.msgs), timeout_s), f"{len(self.msgs)} messages"
            return list(self.msgs)


@pytest.mark.ros
def test_sim_tf_tree_is_complete_stamped_like_joint_states_and_places_the_camera(launch, ros, kin):
    js = Log(ros, JointState, "/joint_states", RELIABLE100)
    tf = Log(ros, TFMessage, "/tf", RELIABLE100)
    try:
        # Real time: flat out, 60 Hz of joint states and TF outrun a Python subscriber on a
        # loaded machine, and this test compares every message of both.
        start_sim(launch, real_time_factor=1.0)
        description = ros.wait_for_message(String, "/robot_description", qos=LATCHED, timeout_s=30).data
        static = ros.wait_for_message(TFMessage, "/tf_static", qos=LATCHED, timeout_s=30)
        # A cloud both logs cover: DDS discovery of their subscriptions may finish late.
        first_js = key_of(js.wait_for(lambda m: len(m) > 0)[0].header.stamp)
        first_tf = key_of(tf.wait_for(lambda m: len(m) > 0)[0].transforms[0].header.stamp)
        cloud = ros.wait_for_message(PointCloud2, "/camera/depth/points", timeout_s=60,
                                     predicate=lambda m: key_of(m.header.stamp) > max(first_js, first_tf))
        t_cloud = key_of(cloud.header.stamp)
        # 0.3 s of sim time past the cloud, and more than 0.5 s past the later first message
        end = max(t_cloud + 300_000_000, max(first_js, first_tf) + 600_000_000)
        js_msgs = js.wait_for(lambda m: key_of(m[-1].header.stamp) >= end)
        tf_msgs = tf.wait_for(lambda m: m and key_of(m[-1].transforms[0].header.stamp) >= end)
    finally:
        ros.node.destroy_subscription(js.sub)
        ros.node.destroy_subscription(tf.sub)

    # /tf_static: one message holding every fixed joint, world -> panda_link0 at identity.
    assert {t.child_frame_id: t.header.frame_id for t in static.transforms} == STATIC_CHILDREN
    w = next(t for t in static.transforms if t.child_frame_id == "panda_link0").transform
    assert (w.translation.x, w.translation.y, w.translation.z) == (0.0, 0.0, 0.0)
    assert (w.rotation.x, w.rotation.y, w.rotation.z, w.rotation.w) == (0.0, 0.0, 0.0, 1.0)

    # /tf: one message per joint state, the 9 moving links, all with the joint state's stamp.
    q_at = {key_of(m.header.stamp): np.array([m.position[list(m.name).index(n)] for n in ALL_JOINTS])
            for m in js_msgs}
    tf_stamps = []
    for m in tf_msgs:
        assert {t.child_frame_id: t.header.frame_id for t in m.transforms} == MOVING_CHILDREN
        stamps = {key_of(t.header.stamp) for t in m.transforms}
        assert len(stamps) == 1
        tf_stamps.append(stamps.pop())
    assert tf_stamps == sorted(tf_stamps) and len(set(tf_stamps)) == len(tf_stamps)
    lo, hi = max(min(q_at), tf_stamps[0]), min(max(q_at), tf_stamps[-1])
    assert hi - lo > 500_000_000, "less than 0.5 s of overlap between /joint_states and /tf"
    assert [s for s in tf_stamps if lo <= s <= hi] == sorted(s for s in q_at if lo <= s <= hi)

    buf = TfBuffer()
    for t in static.transforms:
        tr, r = t.transform.translation, t.transform.rotation
        buf.set_transform_tq(t.header.frame_id, t.child_frame_id, (tr.x, tr.y, tr.z), (r.x, r.y, r.z, r.w),
                             key_of(t.header.stamp), static=True)
    for m in tf_msgs:
        for t in m.transforms:
            tr, r = t.transform.translation, t.transform.rotation
            buf.set_transform(t.header.frame_id, t.child_frame_id,
                              matrix_from_tq((tr.x, tr.y, tr.z), (r.x, r.y, r.z, r.w)), key_of(t.header.stamp))

    # Every URDF link hangs off `world`, and each one's pose at the cloud's stamp is the
    # executor's FK of the joint state with that stamp.
    links = [link.get("name") for link in ET.fromstring(description).findall("link")]
    assert {CAMERA_LINK, CAMERA_FRAME, WORLD_FRAME} | set(STATIC_CHILDREN) | set(MOVING_CHILDREN) == set(links)
    assert t_cloud in q_at, "no joint state with the cloud's stamp"
    q = q_at[t_cloud]
    for link in links:
        T = buf.lookup(WORLD_FRAME, link, t_cloud)
        if link in body_frames(kin.model):
            np.testing.assert_allclose(T, kin.fk(q, link), atol=1e-9, err_msg=link)
    T_cam = buf.lookup(WORLD_FRAME, CAMERA_FRAME, t_cloud)
    T_kin = kin.camera_pose(q)
    assert np.linalg.norm(T_cam[:3, 3] - T_kin[:3, 3]) < 1e-6
    assert rot_err(T_cam, T_kin) < 1e-6
    assert cloud.header.frame_id == CAMERA_FRAME


@pytest.mark.ros
def test_robot_description_is_the_executors_model_and_publish_tf_turns_tf_off(launch, ros, kin):
    tf = Log(ros, TFMessage, "/tf", RELIABLE100)
    try:
        start_sim(launch, camera_rate_hz=0.0, publish_tf="false")
        description = ros.wait_for_message(String, "/robot_description", qos=LATCHED, timeout_s=30).data
        ros.wait_for_message(JointState, "/joint_states", timeout_s=30)
        time.sleep(1.0)
        assert tf.msgs == []
        assert ros.node.count_publishers("/tf") == 0 and ros.node.count_publishers("/tf_static") == 0
    finally:
        ros.node.destroy_subscription(tf.sub)

    model = pin.buildModelFromXML(description)
    data = model.createData()
    assert list(model.names) == list(kin.model.names)
    np.random.seed(7)
    for _ in range(5):
        q = pin.randomConfiguration(model)
        pin.framesForwardKinematics(model, data, q)
        for name in body_frames(kin.model):
            np.testing.assert_allclose(data.oMf[model.getFrameId(name)].homogeneous, kin.fk(q, name), atol=1e-9,
                                       err_msg=name)
        np.testing.assert_allclose(data.oMf[model.getFrameId(CAMERA_FRAME)].homogeneous, kin.camera_pose(q),
                                   atol=1e-9)
