"""Stopping a moving arm: the stop point lies ahead along the motion, the deceleration within limits."""

import numpy as np

from grasp_run.timing import STOP_ACCELERATION_FRACTION, state_at, stopping_trajectory, time_joint_path
from panda_description import ARM_LIMITS
from panda_sim.controllers import TrajectoryFollower, TrajPoint, validate_trajectory


def test_state_at_follows_the_plan_and_rests_at_its_end(params):
    wp = np.array([[0, -0.785, 0, -2.356, 0, 1.571, 0.785], [0.6, -0.5, 0.1, -2.0, 0.1, 1.8, 0.5]])
    traj = time_joint_path(wp, params)
    q, dq = state_at(traj, traj.duration_s / 2)
    assert np.all((q - wp[0]) * (wp[1] - wp[0]) >= 0) and np.abs(dq).max() > 0.1
    q_end, dq_end = state_at(traj, traj.duration_s + 1.0)
    assert np.allclose(q_end, wp[1]) and not dq_end.any()


def test_the_controller_stops_smoothly_where_the_stop_says():
    q = np.array([0.1, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    dq = np.array([0.6, -0.3, 0.2, 0.5, 0.0, -0.4, 0.1])
    stop = stopping_trajectory(q, dq)
    assert 0.05 <= stop.duration_s <= 0.25
    assert np.allclose(stop.positions[0], q + dq * stop.duration_s / 2)
    # Blend it the way the simulated arm controller does: from the commanded state.
    points = [TrajPoint(float(stop.times_s[0]), stop.positions[0].tolist(), [0.0] * 7, [0.0] * 7)]
    follower = TrajectoryFollower(validate_trajectory(list(stop.joint_names), points)[0], 0.0, q, dq)
    ts = np.linspace(0.0, stop.duration_s, 201)
    vel = np.array([follower.sample(t)[1] for t in ts])
    assert np.allclose(vel[0], dq) and np.allclose(vel[-1], 0.0, atol=1e-9)
    assert np.all(vel * np.sign(dq) >= -1e-9)                     # never reverses
    acc = np.abs(np.diff(vel, axis=0) / np.diff(ts)[:, None]).max(axis=0)
    assert np.all(acc <= ARM_LIMITS.ddq_max * STOP_ACCELERATION_FRACTION * 1.01)
    assert np.allclose(follower.sample(stop.duration_s)[0], stop.positions[0])


def test_an_arm_at_rest_stops_where_it_is():
    q = np.array([0.1, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    stop = stopping_trajectory(q, np.zeros(7))
    assert np.allclose(stop.positions[0], q) and stop.duration_s == 0.05
