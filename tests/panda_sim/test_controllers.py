"""Trajectory validation and interpolation, hand logic (no ROS, no pybullet)."""

import numpy as np
import pytest

from panda_description import ARM_JOINTS, ARM_LIMITS, FINGER_JOINTS
from panda_sim.controllers import (
    ArmController,
    HandController,
    TrajectoryError,
    TrajectoryFollower,
    TrajPoint,
    finger_limits,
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


def test_hand_mirrors_one_finger_and_takes_effort_as_force():
    lo, hi = finger_limits()
    hand = HandController(default_force_n=20.0)
    traj, idx = validate_trajectory(["panda_finger_joint1"], [TrajPoint(0.5, [0.01], effort=[12.0])],
                                    FINGER_JOINTS, lo, hi, require_all=False)
    hand.start(traj, idx, 0.0, np.array([0.04, 0.04]))
    tgt, force = hand.command(0.25)
    np.testing.assert_allclose(tgt, [0.025, 0.025])
    assert force == 12.0
    tgt, force = hand.command(1.0)
    np.testing.assert_allclose(tgt, [0.01, 0.01])
    traj, idx = validate_trajectory(FINGER_JOINTS, [TrajPoint(0.1, [0.04, 0.04])], FINGER_JOINTS, lo, hi,
                                    require_all=False)
    hand.start(traj, idx, 1.0, tgt)
    assert hand.command(2.0)[1] == 20.0          # no effort: the default force
    with pytest.raises(TrajectoryError, match="outside"):
        validate_trajectory(FINGER_JOINTS, [TrajPoint(0.1, [0.05, 0.05])], FINGER_JOINTS, lo, hi)
    assert ARM_LIMITS.within(Q0)
