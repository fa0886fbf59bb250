"""Helpers of the executor tests that drive the real nodes: recorders, Trigger calls,
hand-made BestGrasps, ground truth and joint states."""

import threading
import time
from collections import deque

import numpy as np
from geometry_msgs.msg import Pose
from grasp_interfaces.action import Pick
from grasp_interfaces.msg import BestGrasp, GraspCandidate, SimObjects
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState, PointCloud2
from std_srvs.srv import Trigger

from panda_description import ARM_JOINTS
from ros_common.action_client import SafeActionClient

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class Recorder:
    """Records a topic, keeping the newest `keep` messages. Never destroyed: destroying a
    subscription while the probe's executor waits on it can kill the probe's spin thread
    (rclpy InvalidHandle); so it must not keep everything (clouds would fill the memory)."""

    def __init__(self, ros, msg_type, topic, qos=10, keep: int = 3000):
        self._msgs, self.count, self.lock = deque(maxlen=keep), 0, threading.Condition()
        self.sub = ros.node.create_subscription(msg_type, topic, self._cb, qos)

    @property
    def msgs(self) -> list:
        """The messages kept, oldest first (a copy)."""
        return list(self._msgs)

    def _cb(self, m):
        with self.lock:
            self._msgs.append(m)
            self.count += 1
            self.lock.notify_all()

    def wait(self, n: int = 1, timeout_s: float = 30.0):
        """The n-th message since this recorder started, or the oldest one kept when more
        than `keep` came after it before this call took the lock (a flat-out sim publishes
        joint states faster than a loaded test thread runs): a message at least that new."""
        with self.lock:
            assert self.lock.wait_for(lambda: self.count >= n, timeout_s), self.sub.topic_name
            return self._msgs[max(n - 1 - (self.count - len(self._msgs)), 0)]

    def latest(self, timeout_s: float = 30.0):
        self.wait(1, timeout_s)
        with self.lock:
            return self._msgs[-1]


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
    freshly started process can take seconds here): a harmless BestGrasp (out of reach) of a
    fresh cloud is published until a start screens it, which also replaces any earlier
    test's latched grasp. Returns the seconds waited."""
    R = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        stamp = fresh_cloud(ros).header.stamp
        best_grasp_publisher(ros).publish(best_grasp(stamp, [(R, np.array([2.0, 0, 0.3]), 0.05, 1.0)]))
        time.sleep(0.3)
        msg = call(ros, "/grasp_run/start", timeout_s=30.0).message
        if "no feasible candidate" in msg:
            return time.monotonic() - t0
        # still starting: an input not received yet, or TF without the latched /tf_static yet
        assert any(k in msg for k in ("received", "no longer buffered", "s old", "TF cannot place")), msg
    raise AssertionError(f"executor still lacks inputs after {timeout_s} s: {msg}")


def fresh_cloud(ros) -> PointCloud2:
    """The second cloud after now: the executor, already up, has it in its buffer too. One
    recorder per probe, keeping two clouds."""
    if not hasattr(ros, "_test_clouds"):
        ros._test_clouds = Recorder(ros, PointCloud2, "/camera/depth/points", BEST_EFFORT, keep=2)
    clouds = ros._test_clouds
    return clouds.wait(clouds.count + 2, 60.0)


def arm_q(ros) -> np.ndarray:
    if not hasattr(ros, "_test_joints"):
        ros._test_joints = Recorder(ros, JointState, "/joint_states", keep=2)
    js = ros._test_joints.wait(ros._test_joints.count + 1, 10.0)
    return np.array([js.position[list(js.name).index(n)] for n in ARM_JOINTS])


def start_stack(launch, real_time_factor: float = 0.0):
    """The simulator and the executor as processes; returns the executor's process."""
    launch("panda_sim", ["-m", "panda_sim.sim_node", "--ros-args", "--params-file",
                         "config/sim_params.yaml", "-p", f"real_time_factor:={real_time_factor}"],
           ready_topic="/joint_states", ready_service="/sim/reset")
    # The flat-out sim publishes clouds many times faster than real time, so the executor
    # keeps more of them: a test's seconds between its cloud and its trigger must not evict it.
    # ... and its sim seconds pass faster than wall seconds, so a grasp ages faster too.
    age = "60.0" if real_time_factor == 0.0 else "5.0"
    return launch("grasp_run_executor", ["-m", "grasp_run.executor_node", "--ros-args",
                                         "--params-file", "config/grasp_run_params.yaml",
                                         "-p", "cloud_buffer_size:=100", "-p", "use_sim_time:=true",
                                         "-p", f"max_grasp_age_s:={age}"],
                  ready_service="/grasp_run/start", timeout_s=90.0)


class PickClient:
    """One Pick goal, with its feedback kept (the probe's executor spins the client)."""

    _clients: dict = {}

    def __init__(self, ros):
        key = id(ros)
        if key not in self._clients:      # kept for the session: see Recorder on destroying
            self._clients[key] = SafeActionClient(ros.node, Pick, "/grasp_run/pick")
        self.client = self._clients[key]
        assert self.client.wait_for_server(timeout_sec=30.0)
        self.feedback: list = []
        self.handle = None

    def send(self, goal: Pick.Goal | None = None, timeout_s: float = 10.0):
        sent = self.client.send_goal_async(goal or Pick.Goal(),
                                           feedback_callback=lambda m: self.feedback.append(m.feedback))
        self.handle = wait_future(sent, timeout_s)
        return self.handle

    def result(self, timeout_s: float = 180.0):
        return wait_future(self.handle.get_result_async(), timeout_s)

    def wait_stage(self, stages, timeout_s: float = 60.0, detection: int = 1):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if any(f.stage in stages and f.detection == detection for f in list(self.feedback)):
                return
            time.sleep(0.005)
        raise AssertionError(f"no feedback in {stages}: {[(f.detection, f.stage) for f in self.feedback]}")


def wait_future(future, timeout_s: float):
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    assert done.wait(timeout_s), f"no answer within {timeout_s} s"
    return future.result()


def cube_pick(ros, name: str = "red_cube", copies: int = 1, yaw: float = 0.0):
    """Publishes a BestGrasp on `name` from a fresh cloud; returns the object before."""
    truth = Recorder(ros, SimObjects, "/sim/objects", LATCHED)
    obj = objects(truth)[name]
    cloud = fresh_cloud(ros)
    best_grasp_publisher(ros).publish(best_grasp(cloud.header.stamp,
                                                 [(*top_grasp(obj, yaw), 0.048, 1.0)] * copies))
    time.sleep(1.0)
    return truth, obj


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def assert_stopped_smoothly(joints: Recorder, t_request: float, stopped_q) -> None:
    """The arm, moving at t_request [s sim time], came to rest for good within 0.3 s, with no
    jump between joint states, where the executor said it stopped."""
    time.sleep(0.5)
    with joints.lock:
        msgs = list(joints.msgs)
    t = np.array([stamp_s(m) for m in msgs])
    q = np.array([[m.position[list(m.name).index(n)] for n in ARM_JOINTS] for m in msgs])
    dq = np.array([[m.velocity[list(m.name).index(n)] for n in ARM_JOINTS] for m in msgs])
    moving = np.abs(dq).max(axis=1) > 0.02
    assert moving[t <= t_request].any()               # it was moving when asked to stop
    # at rest for good from here (a free motion also rests at each corner of its path)
    stopped_at = t[np.nonzero(moving)[0][-1] + 1]
    assert stopped_at - t_request <= 0.3, (t_request, stopped_at)
    steps = np.abs(np.diff(q, axis=0)).max(axis=1) / np.maximum(np.diff(t), 1e-6)
    assert steps.max() < 3.0                          # rad/s between samples: no jump
    assert np.abs(q[-1] - np.array(stopped_q)).max() < 0.01
