"""The executor's frames and robot model: clouds placed by TF or FK, the model from robot_description.

Plain-Python checks first (the robot model built from the simulator's URDF text is the
planner's model from the package's file; cloud_in_world by TF equals FK), then the node as a
real process fed by this test (no simulator): robot_description and TF from the probe, a
snapshot whose cloud lands where FK puts it, a specific error for a frame TF does not know,
and the fallback to the package's URDF when nothing publishes robot_description.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest
from launch_fixtures import wait_log
from std_msgs.msg import String

from grasp_run.collision_world import RobotCollisionModel
from grasp_run.params import ExecutorParams
from grasp_run.snapshot import SnapshotError, TfFrames, cloud_in_world
from grasp_run.snapshot_file import load_snapshot
from panda_description import ALL_JOINTS, URDF_PATH, PandaKinematics, load_robot_config
from panda_description.urdf import robot_description
from ros_common.cloud import xyz_to_cloud
from ros_common.joint_states import JointHistory
from ros_common.qos import latched, reliable
from ros_common.stamps import ns_from_stamp, stamp_from_ns
from ros_common.tf_buffer import TfBuffer
from ros_common.transforms import transform_points

MS = 10**6
T0 = 500 * 10**9
Q = np.concatenate([load_robot_config().observation_q, [0.04, 0.04]])


@pytest.fixture(scope="module")
def kin() -> PandaKinematics:
    return PandaKinematics()


def table_patch() -> np.ndarray:
    g = np.arange(-0.1, 0.1, 0.01)
    gx, gy = np.meshgrid(0.5 + g, g)
    return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.201)], axis=1)


def robot_tf_links(kin: PandaKinematics) -> tuple[list, list]:
    """(static, dynamic) links (parent, child, T) of a small TF tree at the pose Q."""
    static = [("world", "panda_link0", np.eye(4)),
              ("panda_hand", "camera_optical_frame", kin.config.camera_mount)]
    return static, [("panda_link0", "panda_hand", kin.fk(Q, "panda_hand"))]


def filled_buffer(kin: PandaKinematics) -> TfBuffer:
    buf = TfBuffer()
    static, dynamic = robot_tf_links(kin)
    for parent, child, T in static:
        buf.set_transform(parent, child, T, 0, static=True)
    for parent, child, T in dynamic:
        for t in (T0 - 10 * MS, T0 + 10 * MS):
            buf.set_transform(parent, child, T, t)
    return buf


def joints_at(stamps_ns) -> JointHistory:
    h = JointHistory()
    for t in stamps_ns:
        h.add(list(ALL_JOINTS), Q.tolist(), t)
    return h


# ------------------------------------------------------------------ plain Python

def test_the_model_from_the_sims_urdf_text_is_the_planners_model(kin):
    from_text = PandaKinematics.from_urdf_xml(robot_description())
    assert from_text.model.nq == kin.model.nq == 9
    assert list(from_text.model.names) == list(kin.model.names)
    for frame in kin.model.frames:
        np.testing.assert_allclose(from_text.fk(Q, frame.name), kin.fk(Q, frame.name), atol=1e-12)
    np.testing.assert_allclose(from_text.fk(Q, "camera_optical_frame"), kin.camera_pose(Q), atol=1e-12)
    a, b = RobotCollisionModel(kin, ExecutorParams()), RobotCollisionModel(from_text, ExecutorParams())
    assert a.names == b.names and a.self_pairs == b.self_pairs
    for f in dataclasses.fields(a.envelope):
        np.testing.assert_array_equal(getattr(a.envelope, f.name), getattr(b.envelope, f.name))
    np.testing.assert_array_equal(a.reach_m, b.reach_m)
    for ga, gb in zip(a.base.geometryObjects, b.base.geometryObjects):
        assert ga.parentJoint == gb.parentJoint and ga.meshPath == gb.meshPath
        np.testing.assert_allclose(ga.placement.homogeneous, gb.placement.homogeneous, atol=1e-12)


def test_unusable_urdf_text_is_refused_naming_why():
    with pytest.raises(ValueError, match="cannot build the robot model from the URDF text"):
        PandaKinematics.from_urdf_xml("not xml")
    with pytest.raises(ValueError, match="no frame 'panda_hand'"):
        PandaKinematics.from_urdf_xml('<robot name="r"><link name="a"/></robot>')


def test_cloud_in_world_by_tf_equals_fk(kin):
    world = table_patch()
    cloud = xyz_to_cloud(transform_points(world, np.linalg.inv(kin.camera_pose(Q))).astype(np.float32),
                         "camera_optical_frame", stamp_from_ns(T0))
    tf = TfFrames(filled_buffer(kin), "world")
    by_tf, tf_notes = cloud_in_world(cloud, T0, joints_at([T0]), kin, 0.0015, tf)
    by_fk, fk_notes = cloud_in_world(cloud, T0, joints_at([T0]), kin, 0.0015)
    assert tf_notes == fk_notes == []
    np.testing.assert_allclose(by_tf, by_fk, atol=1e-9)
    np.testing.assert_allclose(by_tf, world, atol=1e-6)          # float32 points


def test_cloud_in_world_by_tf_names_what_is_missing(kin):
    tf = TfFrames(filled_buffer(kin), "world")
    cloud = xyz_to_cloud(np.zeros((4, 3), np.float32), "camera_optcal_frame", stamp_from_ns(T0))
    with pytest.raises(SnapshotError, match=r"TF cannot place the cloud \(frame 'camera_optcal_frame', stamp "
                       r"500\.000 s\) in 'world': .*did you mean 'camera_optical_frame'"):
        cloud_in_world(cloud, T0, joints_at([T0]), kin, 0.0015, tf)
    # 200 ms after the newest /tf sample: the nearest one, with a note naming the gap
    late = xyz_to_cloud(np.zeros((4, 3), np.float32), "camera_optical_frame", stamp_from_ns(T0 + 210 * MS))
    _, notes = cloud_in_world(late, T0 + 210 * MS, joints_at([T0]), kin, 0.0015, tf)
    assert len(notes) == 1 and "no TF at the cloud's stamp" in notes[0]
    assert "'panda_link0' -> 'panda_hand' would extrapolate 200.000 ms into the future" in notes[0]
    # beyond the joint-state horizon (5 s): refused
    with pytest.raises(SnapshotError, match="would extrapolate 9990.000 ms into the future"):
        cloud_in_world(late, T0 + 10 * 10**9, joints_at([T0]), kin, 0.0015, tf)


# ------------------------------------------------------------------ the node

NODE = "grasp_run_executor"


def executor_argv(*extra: str) -> list[str]:
    return ["-m", "grasp_run.executor_node", "--ros-args", "--params-file", "config/grasp_run_params.yaml",
            *extra]


def tf_msg(links, stamp_ns: int):
    from tf2_msgs.msg import TFMessage

    from ros_common.tf_buffer import tq_from_matrix
    from ros_common.tf_listener import transform_msg

    return TFMessage(transforms=[transform_msg(parent, child, *tq_from_matrix(T, child),
                                               stamp_from_ns(stamp_ns)) for parent, child, T in links])


@pytest.mark.ros
def test_executor_takes_the_robot_model_from_robot_description_and_clouds_from_tf(launch, ros, kin, tmp_path):
    from grasp_interfaces.msg import BestGrasp
    from sensor_msgs.msg import JointState, PointCloud2
    from std_srvs.srv import Trigger
    from tf2_msgs.msg import TFMessage

    from ros_common.tf_listener import tf_qos
    from tests.grasp_run.test_executor_params import best_grasp

    description = ros.publisher(String, "/robot_description", latched())
    description.publish(String(data=robot_description()))
    static_pub = ros.publisher(TFMessage, "/tf_static", latched())
    static, dynamic = robot_tf_links(kin)
    static_pub.publish(tf_msg(static, 0))
    node = launch(NODE, executor_argv("-p", f"snapshot_dir:={tmp_path}"), ready_service="/grasp_run/start",
                  timeout_s=90.0)
    wait_log(node, "clouds into 'world' by /tf \\+ /tf_static")   # the last startup line
    log = node.log_path.read_text()
    assert "waiting up to 10 s for the robot model on /robot_description" in log
    assert "robot model from /robot_description (" in log
    pubs = {"joints": ros.publisher(JointState, "/joint_states"),
            "cloud": ros.publisher(PointCloud2, "/camera/depth/points", reliable(5)),
            "best": ros.publisher(BestGrasp, "/best_grasp", latched()),
            "tf": ros.publisher(TFMessage, "/tf", tf_qos())}
    world = table_patch()
    cam_points = transform_points(world, np.linalg.inv(kin.camera_pose(Q))).astype(np.float32)

    def start(frame: str, answered) -> str:
        """Publishes TF, a joint state, a cloud in `frame` and a BestGrasp of it (in empty
        air) until /grasp_run/start's answer satisfies answered()."""
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            stamp = ros.node.get_clock().now().to_msg()
            t = ns_from_stamp(stamp)
            pubs["tf"].publish(tf_msg(dynamic, t - 10 * MS))
            pubs["tf"].publish(tf_msg(dynamic, t + 10 * MS))
            js = JointState(name=list(ALL_JOINTS), position=[float(v) for v in Q])
            js.header.stamp = stamp
            pubs["joints"].publish(js)
            pubs["cloud"].publish(xyz_to_cloud(cam_points, frame, stamp))
            pubs["best"].publish(best_grasp(stamp, [(0.3, 0.3, 0.5), (0.3, -0.3, 0.5)]))
            time.sleep(0.3)
            msg = ros.call(Trigger, "/grasp_run/start", timeout_s=60.0).message
            if answered(msg):
                return msg
        raise AssertionError(f"the executor never gave the expected answer: {msg}")

    for pub in pubs.values():
        ros.wait_matched(pub)
    try:
        answer = start("camera_optical_frame", lambda m: "no feasible candidate" in m)
        assert "no feasible candidate" in answer and "tried 2 of 2" in answer, answer
        saved = sorted(tmp_path.glob("snapshot_*.npz"))
        snap, _ = load_snapshot(saved[-1])
        np.testing.assert_allclose(snap.cloud_world, world, atol=1e-5)
        answer = start("camera_lens", lambda m: "camera_lens" in m)
        assert ("TF cannot place the cloud (frame 'camera_lens'" in answer
                and "in 'world': cannot transform 'camera_lens' into 'world': frame 'camera_lens' is unknown"
                in answer), answer
        assert node.running()
    finally:
        ros.node.destroy_publisher(pubs["best"])        # no latched BestGrasp left for later tests
        ros.node.destroy_publisher(description)


@pytest.mark.ros
def test_without_robot_description_the_executor_falls_back_to_the_packages_urdf(launch):
    node = launch(NODE, executor_argv("-p", "robot_description_timeout_s:=1.0", "-p", "frame_source:=fk"),
                  ready_service="/grasp_run/start", timeout_s=90.0)
    wait_log(node, "clouds into 'world' by forward kinematics of /joint_states")
    log = node.log_path.read_text()
    assert f"no robot model on /robot_description within 1 s: using the package's own URDF {URDF_PATH}" in log
    assert "set urdf_path" in log


@pytest.mark.ros
def test_an_unreadable_urdf_path_stops_the_executor_naming_it(tmp_path):
    import subprocess
    import sys

    from launch_fixtures import REPO_ROOT

    bad = tmp_path / "robot.urdf"
    bad.write_text("<robot name='x'><link name='a'/></robot>")
    for path, why in ((tmp_path / "none.urdf", "is not a file"), (bad, "cannot build the robot model")):
        out = subprocess.run([sys.executable, *executor_argv("-p", f"urdf_path:={path}")], cwd=REPO_ROOT,
                             capture_output=True, text=True, timeout=120)
        text = out.stdout + out.stderr
        assert out.returncode == 1 and why in text and str(path) in text, text
