"""The Pick action with the real simulator and executor: feedback, timings, busy, cancel."""

import re
import subprocess
import sys
import time

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

from action_msgs.msg import GoalStatus  # noqa: E402
from grasp_interfaces.action import Pick  # noqa: E402
from grasp_interfaces.msg import RunEvent, SimObjects  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from grasp_run.progress import STAGES  # noqa: E402
from panda_description import load_robot_config  # noqa: E402
from tests.support.executor_stack import (  # noqa: E402
    LATCHED,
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
    objects,
    stamp_s,
    start_stack,
    top_grasp,
)

RANK = {"SNAPSHOT": 0, "WIDTH": 1, "SCREENING": 1}   # WIDTH and SCREENING alternate per candidate
RANK.update({s: i for i, s in enumerate(STAGES) if s not in RANK})


@pytest.fixture
def realtime_stack(launch):
    """The sim at real time, so a cancel's few milliseconds of wall time are as few of sim time."""
    return start_stack(launch, real_time_factor=1.0)


def test_pick_goal_succeeds_with_feedback_in_order_and_timings_that_add_up(stack, ros):
    executor_has_inputs(ros)
    truth, cube = cube_pick(ros)
    events = Recorder(ros, RunEvent, "/grasp_run/events", 50, keep=200)
    time.sleep(1.0)     # the events reader matches the executor's writer
    pick = PickClient(ros)
    assert pick.send().accepted
    pick.wait_stage(("OPEN",))
    second = PickClient(ros).send()
    assert not second.accepted                                   # one goal at a time
    busy = call(ros, "/grasp_run/start", timeout_s=10.0)
    assert not busy.success and "busy" in busy.message
    answer = pick.result()
    res = answer.result
    assert answer.status == GoalStatus.STATUS_SUCCEEDED and res.success, res.message
    assert "picked and holding" in res.message and res.failed_stage == ""
    stages = [f.stage for f in pick.feedback]
    assert [RANK[s] for s in stages] == sorted(RANK[s] for s in stages), stages
    assert stages[0] == "SNAPSHOT" and stages[-5:] == ["OPEN", "PRE_GRASP", "APPROACH", "CLOSE", "LIFT"]
    assert [(f.candidate, f.candidates) for f in pick.feedback if f.stage == "WIDTH"] == [(1, 1)]
    elapsed = [f.elapsed_s for f in pick.feedback]
    assert elapsed == sorted(elapsed) and elapsed[-1] < res.elapsed_s
    assert list(res.stage_names) == ["SNAPSHOT", "WIDTH", "SCREENING", "OPEN", "PRE_GRASP", "APPROACH",
                                     "CLOSE", "LIFT"]
    assert sum(res.stage_durations_s) == pytest.approx(res.elapsed_s, rel=0.10)
    assert res.candidate_index == 0 and res.candidate_score == pytest.approx(1.0)
    assert abs(res.measured_width_m - 0.040) <= 0.002 and res.network_width_m == pytest.approx(0.048)
    assert res.grasp_pose.header.frame_id == "world"
    assert res.grasp_pose.pose.position.z == pytest.approx(cube.top_z, abs=1e-6)
    assert list(res.stopped_joint_positions) == []
    assert objects(truth)["red_cube"].top_z > cube.top_z + 0.05, res.message
    # grasp_run/events repeats the request, each stage and the answer, with the frozen cloud's stamp
    ours = [e for e in events.msgs if e.request == "pick"]
    assert [e.kind for e in ours] == [RunEvent.REQUEST] + [RunEvent.STAGE] * len(stages) + [RunEvent.ANSWER]
    assert [e.stage for e in ours[1:-1]] == stages and "detections 1" in ours[0].detail
    moving = ("OPEN", "PRE_GRASP", "APPROACH", "CLOSE", "LIFT")    # after the choice: it is known
    assert [e.has_grasp for e in ours[1:-1]] == [s in moving for s in stages]
    answer_event = ours[-1]
    assert answer_event.success and answer_event.message == res.message and answer_event.has_grasp
    assert answer_event.cloud_stamp == res.grasp_pose.header.stamp
    assert answer_event.grasp.position.z == pytest.approx(cube.top_z, abs=1e-6)
    assert answer_event.width == pytest.approx(res.measured_width_m, abs=1e-6)
    assert [e.request for e in events.msgs if e.kind == RunEvent.ANSWER and not e.success] == ["start"]  # busy


def test_a_trigger_answers_what_the_action_reports(stack, ros):
    """/grasp_run/start runs the same code: the same report for the same refusal."""
    executor_has_inputs(ros)
    R = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    cloud = fresh_cloud(ros)
    best_grasp_publisher(ros).publish(best_grasp(cloud.header.stamp, [(R, np.array([1.2, 0, 0.25]), 0.05, 1.0)]))
    time.sleep(1.0)
    trigger = call(ros, "/grasp_run/start", timeout_s=60.0)
    pick = PickClient(ros)
    pick.send()
    answer = pick.result(60.0)
    assert answer.status == GoalStatus.STATUS_ABORTED and not trigger.success
    def untimed(text: str) -> str:
        return re.sub(r"[0-9.]+ s\b", "T s", text)

    assert untimed(answer.result.message) == untimed(trigger.message), (answer.result.message, trigger.message)
    assert answer.result.failed_stage == "SCREENING"
    assert answer.result.candidate_index == -1
    # The console client: the stages as lines (no terminal), the result, exit 1 for a failure.
    cli = subprocess.run([sys.executable, "-m", "grasp_run.pick_cli", "--policy", "top1"],
                         capture_output=True, text=True, timeout=120)
    lines = cli.stdout.splitlines()
    assert cli.returncode == 1, cli.stdout + cli.stderr
    assert "SNAPSHOT" in lines[0] and "WIDTH candidate 1/1" in lines[1], cli.stdout
    assert "failed_stage: SCREENING" in lines and "no feasible candidate" in cli.stdout, cli.stdout


def test_the_console_client_says_when_no_executor_answers():
    cli = subprocess.run([sys.executable, "-m", "grasp_run.pick_cli", "--action", "/nobody/pick", "--wait", "1"],
                         capture_output=True, text=True, timeout=60)
    assert cli.returncode == 2 and "no Pick action server at /nobody/pick" in cli.stderr, cli.stderr


def test_a_refused_detection_is_followed_by_one_from_a_newer_cloud(stack, ros):
    executor_has_inputs(ros)
    truth = Recorder(ros, SimObjects, "/sim/objects", LATCHED)
    cube = objects(truth)["red_cube"]
    R = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    pub = best_grasp_publisher(ros)
    pub.publish(best_grasp(fresh_cloud(ros).header.stamp, [(R, np.array([1.2, 0, 0.25]), 0.05, 1.0)]))
    time.sleep(1.0)
    pick = PickClient(ros)
    pick.send(Pick.Goal(detections=2))
    pick.wait_stage(("SNAPSHOT",), detection=2)       # the first was refused: waiting for a newer one
    pub.publish(best_grasp(fresh_cloud(ros).header.stamp, [(*top_grasp(cube, 0.0), 0.048, 1.0)]))
    answer = pick.result()
    res = answer.result
    assert answer.status == GoalStatus.STATUS_SUCCEEDED and res.detections_screened == 2, res.message
    assert res.message.startswith("detection 1: ") and "no feasible candidate" in res.message, res.message
    assert objects(truth)["red_cube"].top_z > cube.top_z + 0.05, res.message


def test_cancel_while_screening_moves_nothing(stack, ros):
    executor_has_inputs(ros)
    # The blue cube closed across its y faces puts the palm over the taller cylinder:
    # each copy is rejected only after its approach was tried at every depth.
    cube_pick(ros, "blue_cube", copies=30, yaw=0.5)
    arm = Recorder(ros, JointTrajectory, "/panda_arm_controller/joint_trajectory")
    q_before = arm_q(ros)
    pick = PickClient(ros)
    pick.send(Pick.Goal(candidate_policy=Pick.Goal.POLICY_ALL))
    pick.wait_stage(("SCREENING",))
    pick.handle.cancel_goal_async()
    answer = pick.result(60.0)
    res = answer.result
    assert answer.status == GoalStatus.STATUS_CANCELED, res.message
    assert res.failed_stage in ("WIDTH", "SCREENING") and "nothing moved" in res.message, res.message
    assert max(f.candidate for f in pick.feedback) < 30
    time.sleep(0.5)
    assert arm.msgs == [] and np.abs(arm_q(ros) - q_before).max() < 1e-3


def test_cancel_during_pre_grasp_stops_smoothly_then_reset_recovers(realtime_stack, ros):
    executor_has_inputs(ros)
    cube_pick(ros)
    joints = Recorder(ros, JointState, "/joint_states")
    pick = PickClient(ros)
    pick.send()
    pick.wait_stage(("PRE_GRASP",))
    time.sleep(0.6)                                   # well under way
    with joints.lock:
        t_cancel = stamp_s(joints.msgs[-1])
    pick.handle.cancel_goal_async()
    answer = pick.result(60.0)
    res = answer.result
    assert answer.status == GoalStatus.STATUS_CANCELED and res.failed_stage == "PRE_GRASP", res.message
    assert "the arm stopped at" in res.message and len(res.stopped_joint_positions) == 7
    assert_stopped_smoothly(joints, t_cancel, res.stopped_joint_positions)
    reset = call(ros, "/grasp_run/reset", timeout_s=60.0)
    assert reset.success, reset.message
    assert np.abs(arm_q(ros) - load_robot_config().observation_q).max() < 0.02
