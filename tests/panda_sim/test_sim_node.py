"""panda_sim as a real process: cloud geometry at its stamp, tracking, the gripper action, bad input,
services."""

import math
import re
import threading
import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros

from action_msgs.msg import GoalStatus  # noqa: E402
from builtin_interfaces.msg import Duration  # noqa: E402
from control_msgs.action import GripperCommand  # noqa: E402
from grasp_interfaces.msg import SimObjects  # noqa: E402
from grasp_interfaces.srv import RemoveObject, ResetScene  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import CameraInfo, JointState, PointCloud2  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from grasp_harness.processes import wait_log, wait_until  # noqa: E402
from panda_description import ALL_JOINTS, ARM_JOINTS  # noqa: E402
from ros_common.action_client import SafeActionClient  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE1 = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


def start_sim(launch, name="panda_sim", **params):
    argv = ["-m", "panda_sim.sim_node", "--ros-args", "--params-file", "config/sim_params.yaml",
            "-p", "real_time_factor:=0.0"]
    for k, v in params.items():
        argv += ["-p", f"{k}:={v}"]
    return launch(name, argv, ready_topic="/joint_states", ready_service="/sim/reset")


def t_of(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class JointLog:
    """Every /joint_states message by stamp, plus the newest."""

    def __init__(self, ros):
        self.by_stamp, self.first, self.last = {}, None, None
        self.cond = threading.Condition()
        self.sub = ros.node.create_subscription(JointState, "/joint_states", self._cb, 100)

    def _cb(self, m):
        with self.cond:
            self.by_stamp[(m.header.stamp.sec, m.header.stamp.nanosec)] = m
            self.first = self.first or m
            self.last = m
            self.cond.notify_all()

    def wait_until(self, t_s, timeout_s=60.0) -> JointState:
        with self.cond:
            assert self.cond.wait_for(lambda: self.last is not None and t_of(self.last.header.stamp) >= t_s,
                                      timeout_s), f"sim time did not reach {t_s} s"
            return self.last

    def q(self, m=None) -> np.ndarray:
        m = m or self.last
        return np.array([m.position[list(m.name).index(n)] for n in ALL_JOINTS])


def arm_traj(names, qs, times, stamp=None) -> JointTrajectory:
    msg = JointTrajectory()
    msg.joint_names = list(names)
    if stamp is not None:
        msg.header.stamp = stamp
    for q, t in zip(qs, times):
        msg.points.append(JointTrajectoryPoint(positions=[float(x) for x in q],
                                               time_from_start=Duration(sec=int(t), nanosec=int(round((t % 1) * 1e9)))))
    return msg


def done(future, timeout_s=60.0):
    assert wait_until(future.done, timeout_s, period_s=0.01), "no answer"
    return future.result()


class Gripper:
    """A GripperCommand client on the probe's node; keeps each goal's feedback."""

    def __init__(self, ros):
        self.client = SafeActionClient(ros.node, GripperCommand, "/panda_hand_controller/gripper_cmd")
        self.feedback = []

    def send(self, gap_m, max_effort_n=20.0):
        assert self.client.wait_for_server(timeout_sec=30.0)   # the sim starts after the fixture
        goal = GripperCommand.Goal()
        goal.command.position, goal.command.max_effort = gap_m, max_effort_n
        return done(self.client.send_goal_async(goal, lambda m: self.feedback.append(m.feedback)))

    def result(self, handle, timeout_s=60.0):
        res = done(handle.get_result_async(), timeout_s)
        return res.status, res.result

    def wait_feedback(self, predicate, timeout_s=30.0):
        assert wait_until(lambda: any(predicate(f) for f in self.feedback), timeout_s, 0.01), self.feedback
        return next(f for f in self.feedback if predicate(f))


def sim_seconds(node, outcome, n=1):
    """The sim-time duration of the n-th goal the node logged as ending `outcome`."""
    rx = re.compile(rf"gripper goal {outcome}\b.* after ([\d.]+) s")
    lines = []

    def found():
        lines[:] = [m for m in map(rx.search, node.log_tail(400).splitlines()) if m]
        return len(lines) >= n
    assert wait_until(found, 10.0), node.log_tail(40)
    return float(lines[n - 1].group(1))


@pytest.fixture
def jl(ros):
    log = JointLog(ros)
    yield log
    ros.node.destroy_subscription(log.sub)


@pytest.fixture
def gripper(ros):
    g = Gripper(ros)
    yield g
    g.client.destroy()


def decode_cloud(msg: PointCloud2) -> np.ndarray:
    assert [f.name for f in msg.fields] == ["x", "y", "z"] and msg.point_step == 12
    return np.frombuffer(bytes(msg.data), dtype=np.float32).reshape(-1, 3).astype(float)


def test_cloud_at_its_stamp_matches_ground_truth(launch, ros, jl, kin):
    # Real time: as fast as possible, /joint_states outruns a Python subscriber on a loaded
    # machine and reliable KEEP_LAST history drops the one joint state this test looks for.
    start_sim(launch, real_time_factor=1.0)
    objs = ros.wait_for_message(SimObjects, "/sim/objects", qos=LATCHED, timeout_s=30)
    info = ros.wait_for_message(CameraInfo, "/camera/camera_info", qos=RELIABLE1, timeout_s=30)
    assert (info.width, info.height, info.header.frame_id) == (640, 480, "camera_optical_frame")
    # A reliable depth-1 subscriber receives the cloud (the detector's setting). Only a cloud
    # stamped after the log's first joint state can be matched: DDS discovery of the log's
    # subscription may finish late, after the sim has published a few seconds.
    cloud = ros.wait_for_message(
        PointCloud2, "/camera/depth/points", qos=RELIABLE1, timeout_s=30,
        predicate=lambda m: t_of(m.header.stamp) > 0.6 and jl.first is not None
        and t_of(m.header.stamp) > t_of(jl.first.header.stamp))
    assert cloud.header.frame_id == "camera_optical_frame"
    key = (cloud.header.stamp.sec, cloud.header.stamp.nanosec)
    jl.wait_until(t_of(cloud.header.stamp))
    assert key in jl.by_stamp, "no joint state published with the cloud's stamp"
    T = kin.camera_pose(jl.q(jl.by_stamp[key])[:7])
    P = decode_cloud(cloud)
    assert np.isfinite(P).all() and len(P) > 200_000
    W = P @ T[:3, :3].T + T[:3, 3]
    gt = {o.name: o for o in objs.objects}
    assert set(gt) == {"red_cube", "green_cylinder", "blue_cube"}
    far = np.ones(len(W), bool)
    for o in gt.values():
        far &= np.hypot(W[:, 0] - o.pose.position.x, W[:, 1] - o.pose.position.y) > 0.06
    table = W[far & (np.abs(W[:, 2] - 0.2) < 0.02)]
    assert np.median(table[:, 2]) == pytest.approx(0.200, abs=0.002)
    for o in gt.values():
        near = np.hypot(W[:, 0] - o.pose.position.x, W[:, 1] - o.pose.position.y) < 0.01
        assert np.median(W[near, 2]) == pytest.approx(o.top_z, abs=0.003), o.name


def _send_and_wait(ros, jl, msg, duration_s, topic="/panda_arm_controller/joint_trajectory"):
    pub = ros.publisher(JointTrajectory, topic)
    ros.wait_matched(pub)
    t0 = t_of(jl.wait_until(0.0).header.stamp)
    pub.publish(msg)
    return jl.wait_until(t0 + duration_s + 0.6)


def _move(ros, jl, ik, kin, T_goal, dur):
    q_now = jl.q()[:7]
    q_goal = ik(T_goal, q_now)
    assert np.linalg.norm(kin.fk(q_goal)[:3, 3] - T_goal[:3, 3]) < 1e-5
    qs = [q_now + (q_goal - q_now) * s for s in (0.5, 1.0)]
    return _send_and_wait(ros, jl, arm_traj(ARM_JOINTS, qs, [dur / 2, dur]), dur)


def test_trajectory_is_tracked_to_a_millimetre(launch, ros, jl, ik, kin):
    # Real time: flat out, a loaded machine delivers the command late in sim time and the
    # wait below (from the stamp before publishing) can end before the motion does.
    start_sim(launch, camera_rate_hz=0.0, real_time_factor=1.0)
    jl.wait_until(0.2)
    T = kin.fk(jl.q()[:7])
    T[:3, 3] += [0.06, 0.05, -0.08]
    _move(ros, jl, ik, kin, T, 1.5)
    err = np.linalg.norm(kin.fk(jl.q()[:7])[:3, 3] - T[:3, 3])
    assert err < 0.001, f"hand {err * 1000:.2f} mm from the goal"


def test_gripper_stalls_on_a_cube_at_max_effort_and_keeps_it_while_lifting(launch, ros, jl, ik, kin,
                                                                            gripper):
    # Real time, so the test's trajectory commands never race a sim running flat out.
    node = start_sim(launch, camera_rate_hz=0.0, real_time_factor=1.0)
    jl.wait_until(0.2)
    cube = lambda m: next(o for o in m.objects if o.name == "red_cube")  # noqa: E731
    objs = ros.latest(SimObjects, "/sim/objects", qos=LATCHED)
    c0 = cube(objs.wait(10))
    T = kin.fk(jl.q()[:7])
    # hand z points down; the fingertip centre (grasptarget) is 0.105 m below the hand
    T[:3, 3] = [c0.pose.position.x, c0.pose.position.y, c0.pose.position.z + 0.105 + 0.08]
    _move(ros, jl, ik, kin, T, 1.5)
    T[2, 3] -= 0.08
    _move(ros, jl, ik, kin, T, 1.0)
    status, res = gripper.result(gripper.send(0.0, 16.0))
    assert status == GoalStatus.STATUS_SUCCEEDED and res.stalled and not res.reached_goal, res
    assert res.position == pytest.approx(0.040, abs=0.003), res
    assert res.effort == pytest.approx(16.0, rel=0.15), res
    assert sim_seconds(node, "stalled") < 1.5
    fingers = jl.q()[7:]
    assert fingers.sum() == pytest.approx(res.position, abs=0.001), f"fingers at {fingers}"
    T[2, 3] += 0.10
    m = _move(ros, jl, ik, kin, T, 1.5)
    c1 = cube(objs.wait(10, predicate=lambda msg: t_of(msg.header.stamp) >= t_of(m.header.stamp)))
    assert c1.pose.position.z - c0.pose.position.z == pytest.approx(0.10, abs=0.01)


def test_gripper_closes_on_nothing_and_opens_reaching_its_goals(launch, ros, jl, gripper):
    node = start_sim(launch, camera_rate_hz=0.0)
    status, res = gripper.result(gripper.send(0.0, 0.0))      # max_effort 0: the default force
    assert status == GoalStatus.STATUS_SUCCEEDED and res.reached_goal and not res.stalled, res
    assert res.position == pytest.approx(0.0, abs=0.0011), res      # reached: within the 1 mm tolerance
    closing = sim_seconds(node, "reached", 1)
    assert 0.8 <= closing < 1.1, closing                        # 40 mm per finger at 0.05 m/s
    gaps = [f.position for f in gripper.feedback]
    assert len(gaps) >= 3 and gaps == sorted(gaps, reverse=True) and not any(f.reached_goal for f in gripper.feedback)
    status, res = gripper.result(gripper.send(0.08))
    assert status == GoalStatus.STATUS_SUCCEEDED and res.reached_goal and not res.stalled, res
    assert res.position == pytest.approx(0.08, abs=0.0011), res
    opening = sim_seconds(node, "reached", 2)
    assert 0.8 <= opening < 1.1, opening
    jl.wait_until(t_of(jl.wait_until(0.0).header.stamp) + 0.5)
    # the open hand stays open (read over a second: on a loaded machine a joint state may lag)
    assert wait_until(lambda: abs(jl.q()[7:].sum() - 0.08) <= 0.0005, 1.0), jl.q()[7:]


def test_gripper_cancel_holds_the_fingers_where_they_are(launch, ros, jl, gripper):
    # Real time: the physics loop then waits in spin_once between steps, with the goal's task
    # in progress; the cancel must still be served.
    node = start_sim(launch, camera_rate_hz=0.0, real_time_factor=1.0)
    handle = gripper.send(0.0)
    gripper.wait_feedback(lambda f: f.position < 0.07)
    cancel = done(handle.cancel_goal_async(), 10.0)
    assert len(cancel.goals_canceling) == 1
    status, res = gripper.result(handle)
    assert status == GoalStatus.STATUS_CANCELED and not res.reached_goal and not res.stalled, res
    assert 0.005 < res.position < 0.07, res
    jl.wait_until(t_of(jl.wait_until(0.0).header.stamp) + 0.5)
    assert jl.q()[7:].sum() == pytest.approx(res.position, abs=0.001), "the fingers moved on after the cancel"
    wait_log(node, r"gripper goal canceled: the fingers hold where they are", 10.0)


def test_a_new_gripper_goal_preempts_the_running_one_nan_is_refused_a_reset_aborts(launch, ros, gripper):
    node = start_sim(launch, camera_rate_hz=0.0, real_time_factor=1.0)
    first = gripper.send(0.0)
    gripper.wait_feedback(lambda f: f.position < 0.07)
    second = gripper.send(0.08, 10.0)
    status, res = gripper.result(first)
    assert status == GoalStatus.STATUS_ABORTED and not res.reached_goal, res
    assert 0.0 < res.position < 0.07, res
    status, res = gripper.result(second)
    assert status == GoalStatus.STATUS_SUCCEEDED and res.reached_goal, res
    assert res.position == pytest.approx(0.08, abs=0.0011), res
    wait_log(node, r"gripper goal aborted: preempted by a new goal", 10.0)
    assert not gripper.send(math.nan).accepted
    wait_log(node, r"gripper goal rejected: command.position is nan", 10.0)
    assert not gripper.send(0.04, math.inf).accepted
    closing = gripper.send(0.0)                                  # a scene reset ends a goal
    assert ros.call(ResetScene, "/sim/reset", ResetScene.Request(world="pick_place")).success
    assert gripper.result(closing)[0] == GoalStatus.STATUS_ABORTED
    wait_log(node, r"gripper goal aborted: scene reset", 10.0)


@pytest.mark.parametrize("case", ["unknown", "missing", "non_increasing", "nan", "out_of_limits"])
def test_bad_trajectory_is_refused_and_the_arm_stays(launch, ros, jl, case):
    node = start_sim(launch, f"panda_sim_{case}", camera_rate_hz=0.0)
    jl.wait_until(0.2)
    q0 = jl.q()[:7]
    q1 = q0 + 0.2
    names, qs, times = list(ARM_JOINTS), [q1], [0.5]
    if case == "unknown":
        names[3] = "panda_joint_x"
    elif case == "missing":
        names, qs = names[:6], [q1[:6]]
    elif case == "non_increasing":
        qs, times = [q1, q1 + 0.1], [0.5, 0.5]
    elif case == "nan":
        qs = [np.r_[q1[:2], math.nan, q1[3:]]]
    else:
        qs = [np.r_[q1[:3], 0.3, q1[4:]]]       # joint 4 must stay below -0.0698 rad
    _send_and_wait(ros, jl, arm_traj(names, qs, times), 0.5)
    # flat out, 1.1 s of sim time can pass before the sim's callback has run: wait for its
    # answer in the log, then check the arm after it
    wait_until(lambda: "rejected" in node.log_tail(200), 10.0)
    jl.wait_until(t_of(jl.wait_until(0.0).header.stamp) + 0.5)
    assert np.abs(jl.q()[:7] - q0).max() < 1e-3
    words = {"unknown": "unknown joint", "missing": "missing joint", "non_increasing": "not strictly increasing",
             "nan": "NaN", "out_of_limits": "outside its limits"}[case]
    log = node.log_tail(200)
    assert "rejected" in log and words in log, log
    assert node.stop() == 0  # SIGINT: clean exit, code 0


def test_reset_to_clutter_and_remove(launch, ros, jl):
    start_sim(launch, camera_rate_hz=0.0)
    req = ResetScene.Request(world="clutter", arrangement="packed", num_objects=4, seed=5)
    res = ros.call(ResetScene, "/sim/reset", req, timeout_s=60)
    assert res.success, res.message
    objs = ros.wait_for_message(SimObjects, "/sim/objects", qos=LATCHED, predicate=lambda m: len(m.objects) == 4)
    name = objs.objects[0].name
    res = ros.call(RemoveObject, "/sim/remove_object", RemoveObject.Request(name=name))
    assert res.success, res.message
    ros.wait_for_message(SimObjects, "/sim/objects", qos=LATCHED,
                         predicate=lambda m: len(m.objects) == 3 and name not in [o.name for o in m.objects])
    assert not ros.call(RemoveObject, "/sim/remove_object", RemoveObject.Request(name="nope")).success
    assert not ros.call(ResetScene, "/sim/reset", ResetScene.Request(world="no_such_world")).success
    assert ros.call(ResetScene, "/sim/reset", ResetScene.Request(world="pick_place")).success


def test_parameters_are_described_and_the_output_rates_are_live(launch, ros):
    from tests.support.param_services import describe, get, set_one
    start_sim(launch, camera_rate_hz=0.0)
    d = describe(ros, "panda_sim", "camera_rate_hz", "physics_hz", "depth_noise_dropout", "world")
    assert not d["camera_rate_hz"].read_only and "[Hz]" in d["camera_rate_hz"].description
    assert d["physics_hz"].read_only and d["physics_hz"].floating_point_range[0].from_value == 1.0
    r = d["depth_noise_dropout"].floating_point_range[0]
    assert (r.from_value, r.to_value) == (0.0, 1.0) and d["world"].read_only
    read_only = set_one(ros, "panda_sim", "physics_hz", 100.0)
    assert not read_only.successful and "physics_hz" in read_only.reason
    zero = set_one(ros, "panda_sim", "joint_state_rate_hz", 0.0)
    assert not zero.successful and "joint_state_rate_hz: must be > 0.0" in zero.reason
    assert get(ros, "panda_sim", "joint_state_rate_hz") == {"joint_state_rate_hz": 60.0}
    stamps = []
    sub = ros.node.create_subscription(PointCloud2, "/camera/depth/points",
                                       lambda m: stamps.append(t_of(m.header.stamp)), RELIABLE1)
    try:
        time.sleep(1.0)
        assert stamps == []                       # the camera is off
        assert set_one(ros, "panda_sim", "camera_rate_hz", 10).successful   # an int: 10.0
        # the first cloud at the next step, then one on every 0.1 s of sim time. The
        # cloud writer keeps only the latest message (sensor semantics), so a slow
        # reader may miss one: gaps must be whole periods, and most exactly one.
        assert wait_until(lambda: len(stamps) >= 8, 60.0), stamps
        periods = np.diff(stamps[1:8]) / 0.1
        whole = np.round(periods)
        assert np.allclose(periods, whole, atol=1e-5) and np.all(whole >= 1), stamps
        assert np.median(whole) == 1, stamps
    finally:
        ros.node.destroy_subscription(sub)


def test_an_unknown_world_exits_naming_it_and_the_known_ones():
    import subprocess
    import sys

    from launch_fixtures import REPO_ROOT
    out = subprocess.run([sys.executable, "-m", "panda_sim.sim_node", "--ros-args", "--params-file",
                          "config/sim_params.yaml", "-p", "world:=nowhere"],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    text = out.stdout + out.stderr
    assert out.returncode == 2, text
    assert "invalid parameter world: unknown world 'nowhere'" in text and "pick_place" in text
    assert "Traceback" not in text
