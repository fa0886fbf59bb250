"""Trajectory validation and interpolation, gripper goal logic (no ROS, no pybullet)."""

import math

import numpy as np
import pytest

from panda_description import ARM_JOINTS, FINGER_EFFORT_MAX_N
from panda_sim.controllers import (
    ArmController,
    HandController,
    TrajectoryError,
    TrajectoryFollower,
    TrajPoint,
    gripper_goal_problem,
    validate_trajectory,
)

Q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def pts(*qs, dt=1.0, **kw):
    return [TrajPoint((i + 1) * dt, list(q), **kw) for i, q in enumerate(qs)]


@pytest.mark.parametrize("names,points,reason", [
    (list(ARM_JOINTS[:6]) + ["panda_joint9"], pts(Q0), "unknown joint"),
    (list(ARM_JOINTS[:6]), pts(Q0[:6]), "missing joint"),
    (list(ARM_JOINTS[:6]) + ["panda_joint1"], pts(Q0), "duplicate"),
    (list(ARM_JOINTS), [TrajPoint(1.0, list(Q0)), TrajPoint(1.0, list(Q0))], "not strictly increasing"),
    (list(ARM_JOINTS), [TrajPoint(2.0, list(Q0)), TrajPoint(1.0, list(Q0))], "not strictly increasing"),
    (list(ARM_JOINTS), pts(np.r_[Q0[:3], np.nan, Q0[4:]]), "NaN"),
    (list(ARM_JOINTS), pts(np.r_[Q0[:3], 0.5, Q0[4:]]), "panda_joint4 = 0.5000 outside"),
    (list(ARM_JOINTS), [], "no points"),
    (list(ARM_JOINTS), [TrajPoint(1.0, list(Q0[:5]))], "5 positions"),
    (list(ARM_JOINTS), [TrajPoint(1.0, list(Q0), velocities=[0.0] * 7),
                        TrajPoint(2.0, list(Q0), velocities=[float("nan")] * 7)], "velocities contain NaN"),
])
def test_bad_trajectories_name_the_problem(names, points, reason):
    with pytest.raises(TrajectoryError, match=reason):
        validate_trajectory(names, points)


def test_reordered_names_are_mapped():
    names = list(reversed(ARM_JOINTS))
    traj, idx = validate_trajectory(names, pts(Q0[::-1]))
    np.testing.assert_allclose(traj.positions[0], Q0)
    assert idx == list(range(7))


def test_linear_interpolation_prepends_the_current_state():
    q1 = Q0 + 0.2
    traj, _ = validate_trajectory(ARM_JOINTS, pts(q1, dt=2.0))
    f = TrajectoryFollower(traj, t_start=10.0, q_now=Q0)
    assert f.mode == "linear"
    q, dq = f.sample(11.0)
    np.testing.assert_allclose(q, Q0 + 0.1)
    np.testing.assert_allclose(dq, 0.1)
    np.testing.assert_allclose(f.sample(9.0)[0], Q0)       # before start: hold the start
    q, dq = f.sample(13.0)
    np.testing.assert_allclose(q, q1) and np.testing.assert_allclose(dq, 0)
    assert f.done(12.0) and not f.done(11.99)


def test_cubic_and_quintic_hit_waypoints_with_given_velocities():
    q1, q2 = Q0 + 0.1, Q0 + 0.3
    v = [0.2] * 7
    for extra in ({}, {"accelerations": [0.0] * 7}):
        points = [TrajPoint(0.0, list(Q0), [0.0] * 7, **extra), TrajPoint(1.0, list(q1), v, **extra),
                  TrajPoint(2.0, list(q2), [0.0] * 7, **extra)]
        traj, _ = validate_trajectory(ARM_JOINTS, points)
        f = TrajectoryFollower(traj, 0.0, Q0)
        assert f.mode == ("quintic" if extra else "cubic")
        q, dq = f.sample(1.0)
        np.testing.assert_allclose(q, q1, atol=1e-12)
        np.testing.assert_allclose(dq, v, atol=1e-12)
        # smooth: numeric derivative matches the returned velocity mid-segment
        e = 1e-6
        num = (f.sample(1.5 + e)[0] - f.sample(1.5 - e)[0]) / (2 * e)
        np.testing.assert_allclose(num, f.sample(1.5)[1], atol=1e-6)


def test_arm_controller_holds_after_the_end():
    arm = ArmController(Q0)
    np.testing.assert_allclose(arm.command(0.0)[0], Q0)
    traj, _ = validate_trajectory(ARM_JOINTS, pts(Q0 + 0.1))
    arm.start(traj, 0.0, Q0)
    arm.command(5.0)
    assert arm.follower is None
    np.testing.assert_allclose(arm.command(6.0)[0], Q0 + 0.1)


def _run(hand, t0, t1, fingers_of, effort=(0.0, 0.0), dt=1 / 240):
    """Observes samples from t0 to t1 with fingers = fingers_of(t); the last state and its time."""
    st, t = None, t0
    while t < t1 - 1e-12 and not (st and st.finished):
        t += dt
        st = hand.observe(t, fingers_of(t), effort)
    return st, t


def test_hand_ramps_at_its_speed_from_the_target_and_clips_the_goal():
    hand = HandController(default_force_n=15.0, speed_mps=0.05)
    np.testing.assert_allclose(hand.command(0.0)[0], [0.04, 0.04])      # reset: open
    hand.start(-0.01, 0.0, 1.0, [0.04, 0.04])                          # gap < 0: clipped to 0
    assert hand.goal_gap_m == 0.0
    tgt, force = hand.command(1.2)
    np.testing.assert_allclose(tgt, [0.03, 0.03])                       # 0.05 m/s per finger
    assert force == 15.0                                                # max_effort 0: the default
    np.testing.assert_allclose(hand.command(1.8)[0], [0.0, 0.0])        # 40 mm in 0.8 s
    np.testing.assert_allclose(hand.command(5.0)[0], [0.0, 0.0])
    hand.start(0.2, 50.0, 5.0, [0.0, 0.0])                              # gap > 0.08, force > 20 N
    assert hand.goal_gap_m == 0.08 and hand.command(5.0)[1] == FINGER_EFFORT_MAX_N
    np.testing.assert_allclose(hand.command(5.4)[0], [0.02, 0.02])
    hand.start(0.02, 8.0, 5.4, [0.02, 0.02])                            # reverses from the target
    np.testing.assert_allclose(hand.command(5.5)[0], [0.015, 0.015])
    assert hand.command(5.5)[1] == 8.0


def test_a_ramp_starts_where_the_fingers_are_when_its_target_is_behind_them():
    hand = HandController()
    hand.start(0.0, 20.0, 0.0, [0.04, 0.04])        # closes on a 40 mm object: target 0, fingers at 0.02
    hand.start(0.08, 20.0, 2.0, [0.02, 0.02])       # opening starts at the fingers, not at 0
    np.testing.assert_allclose(hand.command(2.1)[0], [0.025, 0.025])


def test_a_goal_is_reached_within_the_tolerance():
    hand = HandController(goal_tolerance_m=0.002)
    hand.start(0.0, 20.0, 0.0, [0.04, 0.04])
    follow = lambda t: hand.command(t)[0] + 0.001          # noqa: E731  (1 mm behind the target)
    st, t = _run(hand, 0.0, 2.0, follow)
    assert st.reached_goal and not st.stalled and not hand.active
    assert st.gap_m == pytest.approx(0.002) and t == pytest.approx(0.8, abs=2 / 240)
    assert hand.command(3.0)[0].tolist() == [0.0, 0.0]


def test_a_goal_stalls_when_the_gap_stops_for_the_stall_window():
    hand = HandController(stall_timeout_s=0.4)
    hand.start(0.0, 12.0, 0.0, [0.04, 0.04])
    on_cube = lambda t: np.maximum(hand.command(t)[0], 0.02)    # noqa: E731  a 40 mm cube
    st, t = _run(hand, 0.0, 3.0, on_cube, effort=(-12.0, 11.0))
    assert st.stalled and not st.reached_goal and not hand.active
    assert st.gap_m == pytest.approx(0.04) and st.effort_n == pytest.approx(11.5)
    assert t == pytest.approx(0.4 + 0.4, abs=2 / 240)              # contact at 0.4 s, then the window
    np.testing.assert_allclose(hand.command(t)[0], [0.0, 0.0], atol=0.001)   # still squeezing


def test_fingers_that_cannot_move_stall_after_one_window_not_before():
    hand = HandController(stall_timeout_s=0.4)
    hand.start(0.0, 20.0, 10.0, [0.02, 0.02])
    st, t = _run(hand, 10.0, 12.0, lambda t: [0.02, 0.02])
    assert st.stalled and t == pytest.approx(10.4, abs=1.5 / 240)
    hand.start(0.0, 20.0, 20.0, [0.02, 0.02])       # slow motion (0.4 mm per window) also stalls
    st, t = _run(hand, 20.0, 22.0, lambda t: [0.02 - (t - 20.0) * 0.0005] * 2)
    assert st.stalled
    hand.start(0.0, 20.0, 30.0, [0.02, 0.02])       # moving 1.2 mm per window does not
    st, _ = _run(hand, 30.0, 31.0, lambda t: [0.02 - (t - 30.0) * 0.0015] * 2)
    assert not st.finished and hand.active


def test_hold_here_keeps_the_fingers_and_the_force():
    hand = HandController()
    hand.start(0.0, 7.0, 0.0, [0.04, 0.04])
    hand.hold_here([0.031, 0.0305])
    assert not hand.active
    tgt, force = hand.command(5.0)
    np.testing.assert_allclose(tgt, [0.031, 0.0305])
    assert force == 7.0
    hand.reset()
    assert hand.command(0.0)[1] == FINGER_EFFORT_MAX_N and hand.command(0.0)[0].tolist() == [0.04, 0.04]


def test_a_new_goal_forgets_the_last_ones_state():
    hand = HandController()
    hand.start(0.08, 20.0, 0.0, [0.04, 0.04])
    assert hand.observe(0.01, [0.04, 0.04], [0.0, 0.0]).reached_goal
    hand.start(0.0, 20.0, 1.0, [0.04, 0.04])
    assert not hand.state.finished and hand.state.gap_m == 0.08


@pytest.mark.parametrize("gap,effort,problem", [
    (math.nan, 10.0, "command.position is nan"), (0.02, math.inf, "command.max_effort is inf"),
    (0.02, 0.0, None), (-1.0, -5.0, None)])
def test_gripper_goal_problems(gap, effort, problem):
    assert gripper_goal_problem(gap, effort) == problem
