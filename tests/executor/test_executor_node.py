"""The executor node with the real simulator: a pick from a BestGrasp, busy, failure, reset."""

import re
import threading
import time

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

from geometry_msgs.msg import Pose  # noqa: E402
from grasp_interfaces.msg import BestGrasp, GraspCandidate, SimObjects  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from sensor_msgs.msg import JointState, PointCloud2  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from panda_description import ARM_JOINTS, load_robot_config  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def stack(launch):
    launch("panda_sim", ["-m", "panda_sim.sim_node", "--ros-args", "--params-file",
                         "config/sim_params.yaml", "-p", "real_time_factor:=0.0"],
           ready_topic="/joint_states", ready_service="/sim/reset")
    launch("grasp_run_executor", ["-m", "grasp_run.executor_node", "--ros-args", "--params-file",
                                  "config/grasp_run_params.yaml"],
           ready_service="/grasp_run/start", timeout_s=90.0)


class Recorder:
    def __init__(self, ros, msg_type, topic, qos=10):
        self.msgs, self.lock = [], threading.Lock()
        self.sub = ros.node.create_subscription(msg_type, topic, self._cb, qos)

    def _cb(self, m):
        with self.lock:
            self.msgs.append(m)


def pose_msg(R, t) -> Pose:
    p = Pose()
    p.position.x, p.position.y, p.position.z = (float(v) for v in t)
    (p.orientation.x, p.orientation.y, p.orientation.z,
     p.orientation.w) = Rotation.from_matrix(R).as_quat().tolist()
    return p


def top_grasp(obj, closing_yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Top-down grasp on an object's top face centre, closing at closing_yaw about z."""
    a = np.array([0.0, 0.0, -1.0])
    c = np.array([-np.sin(closing_yaw), np.cos(closing_yaw), 0.0])
    R = np.column_stack([a, c, np.cross(a, c)])
    t = np.array([obj.pose.position.x, obj.pose.position.y, obj.top_z])
    return R, t


def best_grasp(stamp, grasps) -> BestGrasp:
    bg = BestGrasp()
    bg.pose.header.stamp, bg.pose.header.frame_id = stamp, "world"
    for R, t, width, score in grasps:
        bg.candidates.append(GraspCandidate(pose=pose_msg(R, t), width=width, depth=0.02,
                                            score=score))
    c0 = bg.candidates[0]
    bg.pose.pose, bg.width, bg.depth, bg.score = c0.pose, c0.width, c0.depth, c0.score
    return bg


def objects(ros) -> dict:
    msg = ros.wait_for_message(SimObjects, "/sim/objects", 20.0, LATCHED)
    return {o.name: o for o in msg.objects}


def test_pick_replays_planned_trajectories_unchanged(stack, ros):
    objs = objects(ros)
    cube = objs["red_cube"]
    cloud = ros.wait_for_message(PointCloud2, "/camera/depth/points", 30.0, RELIABLE)
    arm = Recorder(ros, JointTrajectory, "/panda_arm_controller/joint_trajectory")
    far = (np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]]), np.array([1.2, 0.0, 0.25]))
    grasps = [(*far, 0.05, 2.0), (*top_grasp(cube, 0.0), 0.048, 1.0)]  # top-1 out of reach
    pub = ros.publisher(BestGrasp, "/best_grasp", LATCHED)
    pub.publish(best_grasp(cloud.header.stamp, grasps))
    time.sleep(1.0)
    answers = {}
    first = threading.Thread(target=lambda: answers.update(
        run=ros.call(Trigger, "/grasp_run/start", timeout_s=180.0)))
    first.start()
    time.sleep(0.3)
    answers["second"] = ros.call(Trigger, "/grasp_run/start", timeout_s=10.0)
    first.join()
    assert answers["second"].success is False and "busy" in answers["second"].message
    res = answers["run"]
    assert res.success, res.message
    assert "candidate #1" in res.message, res.message
    measured_mm = float(re.search(r"width measured ([0-9.]+) mm", res.message).group(1))
    assert abs(measured_mm - 40.0) <= 1.0, res.message
    lifted = objects(ros)["red_cube"]
    assert lifted.top_z > cube.top_z + 0.05, res.message
    with arm.lock:
        msgs = list(arm.msgs)
    assert len(msgs) == 3
    pts = [np.array([list(p.positions) for p in m.points]) for m in msgs]
    assert all(list(m.joint_names) == list(ARM_JOINTS) for m in msgs)
    # Planned chained segments, replayed unchanged: each starts bit for bit where the
    # previous ended (a re-plan would start from the measured state instead).
    assert np.array_equal(pts[0][-1], pts[1][0]) and np.array_equal(pts[1][-1], pts[2][0])


def test_infeasible_moves_nothing_then_reset(stack, ros):
    cloud = ros.wait_for_message(PointCloud2, "/camera/depth/points", 30.0, RELIABLE)
    arm = Recorder(ros, JointTrajectory, "/panda_arm_controller/joint_trajectory")
    R = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    grasps = [(R, np.array([1.2, 0.0, 0.25]), 0.05, 2.0),     # out of reach
              (R, np.array([0.62, 0.25, 0.30]), 0.05, 1.0)]   # empty air: no width
    pub = ros.publisher(BestGrasp, "/best_grasp", LATCHED)
    pub.publish(best_grasp(cloud.header.stamp, grasps))
    time.sleep(1.0)
    res = ros.call(Trigger, "/grasp_run/start", timeout_s=60.0)
    assert not res.success
    assert "#0" in res.message and "#1" in res.message and "width" in res.message, res.message
    time.sleep(0.5)
    assert arm.msgs == []
    reset = ros.call(Trigger, "/grasp_run/reset", timeout_s=60.0)
    assert reset.success, reset.message
    js = ros.wait_for_message(JointState, "/joint_states", 10.0)
    q = np.array([js.position[list(js.name).index(n)] for n in ARM_JOINTS])
    assert np.abs(q - load_robot_config().observation_q).max() < 0.02
