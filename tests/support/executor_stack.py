"""Helpers of the executor tests that drive the real nodes: recorders, Trigger calls,
hand-made BestGrasps, ground truth and joint states."""

import threading
import time

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose
from grasp_interfaces.msg import BestGrasp, GraspCandidate
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState, PointCloud2
from std_srvs.srv import Trigger

from panda_description import ARM_JOINTS

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class Recorder:
    """Records a topic. Never destroyed: destroying a subscription while the probe's
    executor waits on it can kill the probe's spin thread (rclpy InvalidHandle)."""

    def __init__(self, ros, msg_type, topic, qos=10):
        self.msgs, self.lock = [], threading.Condition()
        self.sub = ros.node.create_subscription(msg_type, topic, self._cb, qos)

    def _cb(self, m):
        with self.lock:
            self.msgs.append(m)
            self.lock.notify_all()

    def wait(self, n: int = 1, timeout_s: float = 30.0):
        with self.lock:
            assert self.lock.wait_for(lambda: len(self.msgs) >= n, timeout_s), self.sub.topic_name
            return self.msgs[n - 1]

    def latest(self, timeout_s: float = 30.0):
        self.wait(1, timeout_s)
        with self.lock:
            return self.msgs[-1]


_CLIENTS: dict = {}


def best_grasp_publisher(ros):
    """The test's latched /best_grasp publisher; the probe destroys it after the test, so
    the next test's executor receives no BestGrasp of this one."""
    return ros.publisher(BestGrasp, "/best_grasp", LATCHED)


def call(ros, name: str, timeout_s: float):
    """Trigger call through a client kept for the session (see Recorder on destroying)."""
    key = (id(ros), name)
    if key not in _CLIENTS:
        _CLIENTS[key] = ros.node.create_client(Trigger, name)
    client = _CLIENTS[key]
    assert client.wait_for_service(timeout_sec=30.0), name
    future = client.call_async(Trigger.Request())
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    assert done.wait(timeout_s), f"{name}: no answer within {timeout_s} s"
    return future.result()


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
        bg.candidates.append(GraspCandidate(pose=pose_msg(R, t), width=float(width),
                                            depth=0.02, score=float(score)))
    c0 = bg.candidates[0]
    bg.pose.pose, bg.width, bg.depth, bg.score = c0.pose, c0.width, c0.depth, c0.score
    return bg


def objects(rec: Recorder) -> dict:
    return {o.name: o for o in rec.latest().objects}


def executor_has_inputs(ros, timeout_s: float = 60.0) -> float:
    """Waits until the executor has joint states, clouds and a BestGrasp (DDS matching of a
    freshly started process can take seconds here). The latched BestGrasp is replaced first
    by a harmless one (out of reach), so no earlier test's grasp can be run by the probing
    calls; returns the seconds waited."""
    R = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    best_grasp_publisher(ros).publish(best_grasp(Time(), [(R, np.array([2.0, 0, 0.3]), 0.05, 1.0)]))
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        msg = call(ros, "/grasp_run/start", 30.0).message
        if "received" not in msg:
            assert "no feasible candidate" in msg, msg
            return time.monotonic() - t0
        time.sleep(0.5)
    raise AssertionError(f"executor still lacks inputs after {timeout_s} s: {msg}")


def fresh_cloud(ros) -> PointCloud2:
    """The second cloud after now: the executor, already up, has it in its buffer too."""
    clouds = Recorder(ros, PointCloud2, "/camera/depth/points", BEST_EFFORT)
    return clouds.wait(2, 60.0)


def arm_q(ros) -> np.ndarray:
    js = Recorder(ros, JointState, "/joint_states").wait(1, 10.0)
    return np.array([js.position[list(js.name).index(n)] for n in ARM_JOINTS])


def start_stack(launch, real_time_factor: float = 0.0):
    """The simulator and the executor as processes; returns the executor's process."""
    launch("panda_sim", ["-m", "panda_sim.sim_node", "--ros-args", "--params-file",
                         "config/sim_params.yaml", "-p", f"real_time_factor:={real_time_factor}"],
           ready_topic="/joint_states", ready_service="/sim/reset")
    # The flat-out sim publishes clouds many times faster than real time, so the executor
    # keeps more of them: a test's seconds between its cloud and its trigger must not evict it.
    return launch("grasp_run_executor", ["-m", "grasp_run.executor_node", "--ros-args",
                                         "--params-file", "config/grasp_run_params.yaml",
                                         "-p", "cloud_buffer_size:=100", "-p", "use_sim_time:=true"],
                  ready_service="/grasp_run/start", timeout_s=90.0)
