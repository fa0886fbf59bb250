"""The executor node with the real simulator: a pick from a BestGrasp, busy, failure, reset, look."""

import re
import threading
import time

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

from grasp_interfaces.msg import SimObjects  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from panda_description import ARM_JOINTS, load_robot_config  # noqa: E402
from tests.support.executor_stack import (  # noqa: E402
    LATCHED,
    Recorder,
    arm_q,
    best_grasp,
    best_grasp_publisher,
    call,
    executor_has_inputs,
    fresh_cloud,
    objects,
    top_grasp,
)

# (object, closing yaw about z, true width along the closing axis). The blue cube (yaw 0.5)
# is closed across its x faces: closing across its y faces puts the 208 mm wide palm over
# the taller cylinder, which screening rightly rejects (approach: panda_hand-cloud).
PICKS = [("red_cube", 0.0, 0.040), ("blue_cube", 0.5 + np.pi / 2, 0.050),
         ("green_cylinder", 0.3, 0.060)]


@pytest.mark.parametrize("name,yaw,truth_m", PICKS)
def test_pick_replays_planned_trajectories_unchanged(stack, ros, name, yaw, truth_m):
    executor_has_inputs(ros)
    truth = Recorder(ros, SimObjects, "/sim/objects", LATCHED)
    cube = objects(truth)[name]
    cloud = fresh_cloud(ros)
    arm = Recorder(ros, JointTrajectory, "/panda_arm_controller/joint_trajectory")
    far = (np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]]), np.array([1.2, 0.0, 0.25]))
    grasps = [(*far, 0.05, 2.0), (*top_grasp(cube, yaw), 0.048, 1.0)]  # top-1 out of reach
    pub = best_grasp_publisher(ros)
    pub.publish(best_grasp(cloud.header.stamp, grasps))
    time.sleep(1.0)
    answers = {}
    first = threading.Thread(target=lambda: answers.update(
        run=ros.call(Trigger, "/grasp_run/start", timeout_s=180.0)))
    first.start()
    time.sleep(0.3)
    answers["second"] = call(ros, "/grasp_run/start", timeout_s=10.0)
    first.join()
    assert answers["second"].success is False and "busy" in answers["second"].message
    res = answers["run"]
    assert res.success, res.message
    assert "candidate #1" in res.message and "WARNING" not in res.message, res.message
    measured_mm = float(re.search(r"width measured ([0-9.]+) mm", res.message).group(1))
    # 2 mm here, not the synthetic clouds' 1 mm: the span is max - min, an extreme-value
    # statistic, and the sim's depth noise on the cylinder's side points adds ~1.5 mm.
    assert abs(measured_mm - truth_m * 1e3) <= 2.0, res.message
    time.sleep(0.5)
    lifted = objects(truth)[name]
    assert lifted.top_z > cube.top_z + 0.05, res.message
    time.sleep(2.0)  # held: still up 2 s later (HOLD keeps the grip)
    assert objects(truth)[name].top_z > cube.top_z + 0.05, res.message
    with arm.lock:
        msgs = list(arm.msgs)
    assert len(msgs) == 3
    pts = [np.array([list(p.positions) for p in m.points]) for m in msgs]
    assert all(list(m.joint_names) == list(ARM_JOINTS) for m in msgs)
    # Planned chained segments, replayed unchanged: each starts bit for bit where the
    # previous ended (a re-plan would start from the measured state instead).
    assert np.array_equal(pts[0][-1], pts[1][0]) and np.array_equal(pts[1][-1], pts[2][0])
    # The planned hand path, latched for RViz: the three motions, chained, lift going up.
    path = ros.wait_for_message(MarkerArray, "/grasp_run/planned_path", 10.0, LATCHED)
    strips = {m.ns: np.array([[p.x, p.y, p.z] for p in m.points]) for m in path.markers[1:]}
    assert list(strips) == ["pre_grasp", "approach", "lift"]
    assert [len(s) for s in strips.values()] == [len(p) for p in pts]
    assert np.allclose(strips["approach"][-1], strips["lift"][0], atol=1e-9)
    assert strips["lift"][-1][2] - strips["lift"][0][2] == pytest.approx(0.10, abs=0.005)


def test_infeasible_moves_nothing_then_reset(stack, ros):
    executor_has_inputs(ros)
    cloud = fresh_cloud(ros)
    arm = Recorder(ros, JointTrajectory, "/panda_arm_controller/joint_trajectory")
    R = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    grasps = [(R, np.array([1.2, 0.0, 0.25]), 0.05, 2.0),     # out of reach
              (R, np.array([0.62, 0.25, 0.30]), 0.05, 1.0)]   # empty air: no width
    pub = best_grasp_publisher(ros)
    pub.publish(best_grasp(cloud.header.stamp, grasps))
    time.sleep(1.0)
    res = call(ros, "/grasp_run/start", timeout_s=60.0)
    assert not res.success
    assert "#0" in res.message and "#1" in res.message and "width" in res.message, res.message
    time.sleep(0.5)
    assert arm.msgs == []
    reset = call(ros, "/grasp_run/reset", timeout_s=60.0)
    assert reset.success, reset.message
    js = Recorder(ros, JointState, "/joint_states").wait(1, 10.0)
    q = np.array([js.position[list(js.name).index(n)] for n in ARM_JOINTS])
    assert np.abs(q - load_robot_config().observation_q).max() < 0.02


def test_look_visits_the_look_around_poses_in_turn_and_reset_starts_over(stack, ros):
    executor_has_inputs(ros)
    cfg = load_robot_config()
    for k in (0, 1):
        res = call(ros, "/grasp_run/look", timeout_s=60.0)
        assert res.success and f"look-around pose {k + 1} of 3" in res.message, res.message
        assert np.abs(arm_q(ros) - cfg.look_around_q[k]).max() < 0.02
    reset = call(ros, "/grasp_run/reset", timeout_s=60.0)
    assert reset.success and "observation pose" in reset.message, reset.message
    assert np.abs(arm_q(ros) - cfg.observation_q).max() < 0.02
    res = call(ros, "/grasp_run/look", timeout_s=60.0)
    assert res.success and "look-around pose 1 of 3" in res.message, res.message
    call(ros, "/grasp_run/reset", timeout_s=60.0)
    log = stack.log_path.read_text(errors="replace")
    assert "look: at look-around pose 2 of 3" in log and "reset: gripper open" in log, stack.log_tail()


def test_a_failed_look_is_logged_and_the_executor_keeps_answering(launch, ros):
    """A reset that succeeds, then a look that cannot finish once the sim has stopped: both
    answers reach the log (info, then warning) and the node still answers afterwards."""
    sim = launch("panda_sim", ["-m", "panda_sim.sim_node", "--ros-args", "--params-file",
                               "config/sim_params.yaml", "-p", "real_time_factor:=0.0"],
                 ready_topic="/joint_states", ready_service="/sim/reset")
    executor = launch("grasp_run_executor", ["-m", "grasp_run.executor_node", "--ros-args",
                                             "--params-file", "config/grasp_run_params.yaml",
                                             "-p", "use_sim_time:=true"],
                      ready_service="/grasp_run/start", timeout_s=90.0)
    executor_has_inputs(ros)
    assert call(ros, "/grasp_run/reset", timeout_s=60.0).success
    sim.stop()
    look = call(ros, "/grasp_run/look", timeout_s=120.0)
    assert not look.success and look.message.startswith("look: "), look.message
    again = call(ros, "/grasp_run/reset", timeout_s=60.0)
    assert again.message.startswith("reset: ") and executor.running(), executor.log_tail()
    log = executor.log_path.read_text(errors="replace")
    assert "[WARN]" in log and look.message.splitlines()[0] in log, executor.log_tail()


def test_object_gone_after_detection_is_closing_on_nothing(stack, ros):
    """The snapshot still shows the cube, so screening plans the pick; the sim no longer has
    it, so the fingers close on air. The executor must say so, not report a pick."""
    from grasp_interfaces.srv import RemoveObject

    executor_has_inputs(ros)
    truth = Recorder(ros, SimObjects, "/sim/objects", LATCHED)
    cube = objects(truth)["red_cube"]
    cloud = fresh_cloud(ros)
    best_grasp_publisher(ros).publish(best_grasp(cloud.header.stamp, [(*top_grasp(cube, 0.0), 0.04, 1.0)]))
    time.sleep(1.0)
    gone = ros.call(RemoveObject, "/sim/remove_object", RemoveObject.Request(name="red_cube"), 30.0)
    assert gone.success, gone.message
    res = call(ros, "/grasp_run/start", timeout_s=180.0)
    assert not res.success, res.message
    # CLOSE judges once the fingers have moved and stopped (CloseWatch), so a hand command
    # that reaches a flat-out sim late is still judged at CLOSE, not only after LIFT.
    assert "CLOSE: closed on nothing" in res.message and "gripper opened" in res.message, res.message
    js = Recorder(ros, JointState, "/joint_states").wait(1, 10.0)
    fingers = np.array([js.position[list(js.name).index(n)] for n in ("panda_finger_joint1", "panda_finger_joint2")])
    assert np.all(fingers > 0.035), fingers  # opened again after the failed close
