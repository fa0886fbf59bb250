"""The executor's parameters on a real node, fed by this test (no simulator): described
ranges, refused sets, live values in the next run, and a bad override exits naming it."""

import subprocess
import sys
import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros

from geometry_msgs.msg import Pose  # noqa: E402
from grasp_interfaces.msg import BestGrasp, GraspCandidate  # noqa: E402
from launch_fixtures import REPO_ROOT  # noqa: E402
from sensor_msgs.msg import JointState, PointCloud2  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from panda_description import ALL_JOINTS, URDF_PATH, load_robot_config  # noqa: E402
from ros_common import qos  # noqa: E402
from ros_common.cloud import xyz_to_cloud  # noqa: E402
from tests.support.param_services import describe, get, set_one  # noqa: E402

NODE = "grasp_run_executor"
# No simulator here: clouds placed by forward kinematics of the joint states this test sends,
# and the robot model from the package's URDF file (nothing publishes robot_description).
ARGV = ["-m", "grasp_run.executor_node", "--ros-args", "--params-file",
        "config/grasp_run_params.yaml", "-p", "frame_source:=fk", "-p", f"urdf_path:={URDF_PATH}"]


def best_grasp(stamp, points) -> BestGrasp:
    """Top-down candidates at `points` (empty air: the width scan finds no cloud there)."""
    msg = BestGrasp()
    msg.pose.header.stamp, msg.pose.header.frame_id = stamp, "world"
    for k, (x, y, z) in enumerate(points):
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = x, y, z
        pose.orientation.y = pose.orientation.w = np.sqrt(0.5)   # approach along -z
        msg.candidates.append(GraspCandidate(pose=pose, width=0.04, depth=0.02,
                                             score=1.0 - 0.1 * k))
    c0 = msg.candidates[0]
    msg.pose.pose, msg.width, msg.depth, msg.score = c0.pose, c0.width, c0.depth, c0.score
    return msg


def publish_inputs(ros, pubs) -> None:
    """A joint state and a table-patch cloud with one stamp, and a BestGrasp from that cloud."""
    stamp = ros.node.get_clock().now().to_msg()
    q = np.concatenate([load_robot_config().observation_q, [0.04, 0.04]])
    js = JointState(name=list(ALL_JOINTS), position=[float(v) for v in q])
    js.header.stamp = stamp
    g = np.arange(-0.1, 0.1, 0.01)
    gx, gy = np.meshgrid(0.5 + g, g)
    table = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.201)], axis=1)
    pubs["joints"].publish(js)
    pubs["cloud"].publish(xyz_to_cloud(table.astype(np.float32), "world", stamp))
    pubs["best"].publish(best_grasp(stamp, [(0.3, 0.3, 0.5), (0.3, -0.3, 0.5), (0.7, 0.3, 0.5)]))


def start_until_screened(ros, pubs, timeout_s: float = 60.0) -> str:
    """Publishes the inputs until a /grasp_run/start screens them; its answer."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        publish_inputs(ros, pubs)
        time.sleep(0.3)
        msg = ros.call(Trigger, "/grasp_run/start", timeout_s=60.0).message
        if "no feasible candidate" in msg:
            return msg
    raise AssertionError(f"the executor never screened the inputs: {msg}")


def test_parameters_described_refused_and_live(launch, ros):
    launch(NODE, ARGV, ready_service="/grasp_run/start", timeout_s=90.0)
    d = describe(ros, NODE, "lift_height_m", "velocity_scale", "cloud_buffer_size",
                 "width_plateau_tol")
    lift = d["lift_height_m"]
    assert not lift.read_only and lift.floating_point_range[0].from_value == 0.0
    assert "lift" in lift.description and "Live" in lift.description
    v = d["velocity_scale"].floating_point_range[0]
    assert (v.from_value, v.to_value) == (0.0, 1.0)
    assert d["cloud_buffer_size"].read_only and "[relative]" in d["width_plateau_tol"].description
    pubs = {"joints": ros.publisher(JointState, "/joint_states"),
            "cloud": ros.publisher(PointCloud2, "/camera/depth/points", qos.reliable(5)),
            "best": ros.publisher(BestGrasp, "/best_grasp", qos.latched())}
    try:
        first = start_until_screened(ros, pubs)
        assert "tried 3 of 3" in first and "no cloud points within 80 mm" in first, first
        read_only = set_one(ros, NODE, "cloud_buffer_size", 3)
        assert not read_only.successful and "cloud_buffer_size" in read_only.reason
        negative = set_one(ros, NODE, "lift_height_m", -0.1)
        # rclpy's range check (the declared range) answers before our own check would
        assert not negative.successful and "lift_height_m" in negative.reason, negative.reason
        assert get(ros, NODE, "lift_height_m") == {"lift_height_m": 0.1}
        assert set_one(ros, NODE, "max_candidates", 1).successful
        assert set_one(ros, NODE, "width_scan_r_max", 0.06).successful
        narrow = set_one(ros, NODE, "width_scan_r_min", 0.07)     # above the new r_max
        assert not narrow.successful and "width_scan_r_max" in narrow.reason
        second = start_until_screened(ros, pubs)
        assert "tried 1 of 3" in second and "no cloud points within 60 mm" in second, second
    finally:
        ros.node.destroy_publisher(pubs["best"])   # no latched BestGrasp left for later tests


def test_a_bad_override_after_the_params_file_exits_naming_it():
    out = subprocess.run([sys.executable, *ARGV, "-p", "lift_height_m:=abc",
                          "-p", "approach_dist_m:=-0.05", "-p", "max_candidates:=2.5"],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    text = out.stdout + out.stderr
    assert out.returncode == 2, text
    assert "invalid parameter lift_height_m: must be a number, got 'abc'" in text
    assert "invalid parameter approach_dist_m: must be >= 0.0, got -0.05" in text
    assert "invalid parameter max_candidates: must be an integer, got 2.5" in text
    assert "Traceback" not in text
