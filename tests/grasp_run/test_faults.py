"""The executor refuses what is no longer true: stale grasps, lost clouds, a robot that went quiet;
grasp_run/stop halts a moving arm."""

import os
import signal
import threading
import time

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

from action_msgs.msg import GoalStatus  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from panda_description import load_robot_config  # noqa: E402
from ros_common.process_guard import ALLOW_DUPLICATE_ENV  # noqa: E402
from tests.support.executor_stack import (  # noqa: E402
    PickClient,
    Recorder,
    arm_q,
    assert_stopped_smoothly,
    best_grasp,
    best_grasp_publisher,
    call,
    cube_pick,
    executor_has_inputs,
    fresh_cloud,
    stamp_s,
    start_stack,
)

SIM_ARGV = ["-m", "panda_sim.sim_node", "--ros-args", "--params-file", "config/sim_params.yaml",
            "-p", "real_time_factor:=1.0"]


@pytest.fixture
def realtime_stack(launch):
    return start_stack(launch, real_time_factor=1.0)


def test_a_stale_grasp_is_refused_and_nothing_moves(realtime_stack, ros):
    executor_has_inputs(ros)
    cube_pick(ros)                                   # a good grasp ... that nobody renews
    arm = Recorder(ros, JointTrajectory, "/panda_arm_controller/joint_trajectory")
    time.sleep(5.5)                                  # max_grasp_age_s is 5 s
    t0 = time.monotonic()
    res = call(ros, "/grasp_run/start", timeout_s=30.0)
    assert time.monotonic() - t0 < 1.0, res.message
    assert not res.success and "s old (max_grasp_age_s 5): is the detector running?" in res.message
    time.sleep(0.5)
    assert arm.msgs == []


def test_a_grasp_whose_cloud_is_gone_is_refused(stack, ros):
    executor_has_inputs(ros)
    cloud = fresh_cloud(ros)
    stamp = cloud.header.stamp
    stamp.nanosec = (stamp.nanosec + 250_000_000) % 1_000_000_000   # between two 2 Hz clouds
    R = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    best_grasp_publisher(ros).publish(best_grasp(stamp, [(R, np.array([0.5, 0, 0.25]), 0.05, 1.0)]))
    time.sleep(1.0)
    res = call(ros, "/grasp_run/start", timeout_s=30.0)
    assert not res.success and "is no longer buffered" in res.message, res.message
    assert "refused" in res.message and "allow_cloud_fallback" in res.message


def test_sim_lost_during_pre_grasp_ends_the_run_then_a_new_sim_works(launch, ros):
    sim = launch("panda_sim", SIM_ARGV, ready_topic="/joint_states", ready_service="/sim/reset")
    launch("grasp_run_executor", ["-m", "grasp_run.executor_node", "--ros-args", "--params-file",
                                  "config/grasp_run_params.yaml", "-p", "use_sim_time:=true"],
           ready_service="/grasp_run/start", timeout_s=90.0)
    executor_has_inputs(ros)
    cube_pick(ros)
    pick = PickClient(ros)
    pick.send()
    pick.wait_stage(("PRE_GRASP",))
    time.sleep(0.3)
    os.killpg(sim.pgid, signal.SIGKILL)             # a crash: no goodbye on DDS
    t_lost = time.monotonic()
    answer = pick.result(30.0)
    res = answer.result
    assert time.monotonic() - t_lost < 2.0, res.message
    assert answer.status == GoalStatus.STATUS_ABORTED and res.failed_stage == "PRE_GRASP", res.message
    assert "the robot driver or sim stopped" in res.message or "the sim stopped" in res.message, res.message
    reset = call(ros, "/grasp_run/reset", timeout_s=30.0)
    assert not reset.success and "stopped" in reset.message, reset.message
    fresh = Recorder(ros, JointState, "/joint_states")
    # The dead sim's endpoints stay in the DDS graph until their lease ends, so "ready" here
    # means a joint state from the new process.
    # A killed node's entry stays in the DDS graph until its lease ends: start beside it.
    launch("panda_sim_again", SIM_ARGV, env={ALLOW_DUPLICATE_ENV: "1"})
    fresh.wait(1, 60.0)
    deadline = time.monotonic() + 30.0
    while not (again := call(ros, "/grasp_run/reset", timeout_s=60.0)).success:
        assert time.monotonic() < deadline, again.message      # until the executor hears it too
        time.sleep(0.5)
    executor_has_inputs(ros)
    cube_pick(ros)
    picked = call(ros, "/grasp_run/start", timeout_s=120.0)
    assert picked.success, picked.message
    # Until the killed sim's entry leaves the graph, later tests' sims would refuse to start.
    deadline = time.monotonic() + 60.0
    while [n for n in ros.node.get_node_names_and_namespaces()].count(("panda_sim", "/")) > 1:
        assert time.monotonic() < deadline, "the killed sim is still in the DDS graph"
        time.sleep(0.5)


def test_stop_halts_a_moving_arm_then_reset_recovers(realtime_stack, ros):
    executor_has_inputs(ros)
    assert not call(ros, "/grasp_run/stop", timeout_s=10.0).success      # nothing to stop
    cube_pick(ros)
    joints = Recorder(ros, JointState, "/joint_states")
    answers = {}
    run = threading.Thread(target=lambda: answers.update(start=call(ros, "/grasp_run/start", 120.0)))
    run.start()
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:                # until the arm is on its way to the hover pose
        if max(abs(v) for v in joints.latest().velocity[:7]) > 0.1:
            break
        time.sleep(0.01)
    time.sleep(0.4)
    with joints.lock:
        t_stop = stamp_s(joints.msgs[-1])
    stop = call(ros, "/grasp_run/stop", timeout_s=10.0)
    run.join(60.0)
    res = answers["start"]
    assert stop.success and not res.success, (stop.message, res.message)
    assert "stopped by grasp_run/stop during PRE_GRASP: the arm stopped at" in res.message, res.message
    stopped = [float(v) for v in res.message.split("stopped at [")[1].split("]")[0].split(",")]
    assert_stopped_smoothly(joints, t_stop, np.round(stopped, 3))
    reset = call(ros, "/grasp_run/reset", timeout_s=60.0)
    assert reset.success, reset.message
    assert np.abs(arm_q(ros) - load_robot_config().observation_q).max() < 0.02
