"""The view's message routing on a real viser server (no browser, no ROS graph)."""

import numpy as np
import pytest
import viser
from geometry_msgs.msg import Point, TransformStamped
from grasp_interfaces.msg import BestGrasp, GraspCandidate, RunEvent
from rclpy.serialization import serialize_message
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from grasp_view.glyph import gripper_segments, score_colours
from grasp_view.scene import StackScene
from grasp_view.stack_view import StackView
from grasp_view.viewer_node import first_stamp_ns
from panda_description.urdf import robot_description
from ros_common.cloud import xyz_to_cloud
from ros_common.stamps import stamp_from_ns


@pytest.fixture(scope="module")
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


@pytest.fixture
def view(server):
    server.scene.reset()
    return StackView(StackScene(server, "test"))


def transform(parent, child, xyz, stamp_ns, quat=(0.0, 0.0, 0.0, 1.0)) -> TransformStamped:
    ts = TransformStamped()
    ts.header.frame_id, ts.child_frame_id = parent, child
    ts.header.stamp = stamp_from_ns(stamp_ns)
    ts.transform.translation.x, ts.transform.translation.y, ts.transform.translation.z = xyz
    r = ts.transform.rotation
    r.x, r.y, r.z, r.w = quat
    return ts


def test_gripper_segments_put_the_fingers_at_half_the_width_along_the_closing_axis():
    R = Rotation.from_euler("y", 90, degrees=True).as_matrix()   # approach straight down
    t = np.array([0.5, 0.0, 0.25])
    seg = gripper_segments(R, t, 0.04, 0.02)
    fingers = seg[:2]
    assert np.allclose(fingers[0, 1], t + 0.02 * R[:, 0] + 0.02 * R[:, 1])    # a fingertip
    assert np.allclose(fingers[1, 1], t + 0.02 * R[:, 0] - 0.02 * R[:, 1])
    assert np.linalg.norm(fingers[0, 1] - fingers[1, 1]) == pytest.approx(0.04)
    assert fingers[0, 0][2] > fingers[0, 1][2]          # the palm is above the tips
    colours = score_colours(np.array([0.9, 0.5, 0.1]))
    assert colours[0].tolist() == [255, 0, 0] and colours[-1].tolist() == [0, 0, 255]


def test_a_cloud_is_drawn_in_world_by_the_tf_at_its_stamp(view):
    stamp = 5_000_000_000
    view.on_tf(TFMessage(transforms=[transform("world", "base", (1.0, 0.0, 0.0), 0)]), static=True)
    # the moving camera link: at the cloud's stamp it stands 0.2 m up; other stamps differ
    for t_ns, z in ((stamp - 16_666_667, 0.1), (stamp, 0.2), (stamp + 16_666_667, 0.3)):
        view.on_tf(TFMessage(transforms=[transform("base", "cam", (0.0, 0.0, z), t_ns)]))
    pts = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [np.nan, 0.0, 1.0]], np.float32)
    cloud = xyz_to_cloud(pts, "cam", stamp_from_ns(stamp))
    assert view.can_place(cloud)
    note = view.on_cloud(cloud)
    assert "2 of 3 points drawn" in note
    drawn = view.scene._cloud.points.astype(np.float64)
    assert np.allclose(drawn, [[1.0, 0.0, 1.2], [1.1, 0.0, 1.2]], atol=2e-3)   # float16 in viser


def test_a_cloud_without_tf_says_which_frame_is_missing(view):
    note = view.on_cloud(xyz_to_cloud(np.zeros((5, 3), np.float32), "nowhere", stamp_from_ns(1)))
    assert note.startswith("cloud not placed") and "nowhere" in note


def test_grasps_the_robot_the_path_and_the_executors_answer_reach_the_scene(view, server):
    view.on_robot_description(String(data=robot_description()))
    view.on_joint_state(JointState(name=["panda_joint1", "panda_joint4"], position=[0.3, -2.0]))
    best = BestGrasp()
    for score, x in ((0.9, 0.5), (0.4, 0.6)):
        c = GraspCandidate(width=0.04, depth=0.02, score=score)
        c.pose.position.x, c.pose.orientation.w = x, 1.0
        best.candidates.append(c)
    view.on_best_grasp(best)
    path = MarkerArray(markers=[Marker(action=Marker.DELETEALL),
                                Marker(ns="approach", type=Marker.LINE_STRIP,
                                       points=[Point(x=0.5), Point(x=0.5, z=0.1), Point(x=0.5, z=0.2)])])
    view.on_planned_path(path)
    answer = RunEvent(kind=RunEvent.ANSWER, request="pick", success=False, stage="CLOSE",
                      message="failed: CLOSE: the fingers closed on nothing", has_grasp=True, width=0.041)
    answer.grasp.orientation.w = 1.0
    view.on_event(answer)
    names = set(server.scene._handle_from_node_name)
    assert {"/grasps/best", "/grasps/others", "/path/approach", "/chosen", "/robot"} <= names
    assert "pick failed at CLOSE" in view.scene.stage.content
    assert "closed on nothing" in view.scene.answer.content
    view.on_event(RunEvent(kind=RunEvent.STAGE, request="pick", stage="WIDTH", detail="0.1 s  WIDTH 1/3"))
    assert "WIDTH 1/3" in view.scene.stage.content


def test_the_stamp_of_a_serialized_tf_message_is_read_from_its_bytes():
    msg = TFMessage(transforms=[transform("a", "b", (0.0, 0.0, 0.0), 12_000_000_345)])
    assert first_stamp_ns(serialize_message(msg)) == 12_000_000_345
    assert first_stamp_ns(serialize_message(TFMessage())) is None
