"""Cartesian lines (waypoints, straightness, rejections) and their Ruckig timing."""

import numpy as np
import pytest

from grasp_run.cartesian import line_positions, plan_cartesian_line
from grasp_run.collision_world import CollisionWorld, SceneCloud, make_octree
from grasp_run.free_motion import segment_steps
from grasp_run.timing import scaled_limits, time_joint_path, time_smooth_path


def distance_to_line(p, a, b):
    u = (b - a) / np.linalg.norm(b - a)
    d = p - a
    return np.linalg.norm(d - np.outer(d @ u, u), axis=1)


@pytest.fixture(scope="module")
def line(planner, params):
    kin = planner.kin
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, :3] = T[:3, :3] @ np.array([[0.8, -0.6, 0], [0.6, 0.8, 0], [0, 0, 1]])
    T[:3, 3] = [0.5, 0.1, 0.40]
    q0 = planner.ik.solve(T, [kin.config.observation_q])[0]
    world = CollisionWorld(planner.robot, None, None)
    p_end = T[:3, 3] + np.array([0.03, -0.02, -0.08])  # oblique, 87 mm
    plan = plan_cartesian_line(kin, planner.ik, world, q0, p_end, T[:3, :3], params)
    return T, p_end, plan


def test_waypoints_on_the_line_at_most_5mm_apart(planner, params, line):
    T, p_end, plan = line
    assert plan.ok, plan.reason
    assert np.all(np.linalg.norm(np.diff(plan.positions, axis=0), axis=1) <= 0.005 + 1e-9)
    hand = np.array([planner.kin.fk(q) for q in plan.waypoints])
    assert distance_to_line(hand[:, :3, 3], T[:3, 3], p_end).max() <= 0.001
    assert np.linalg.norm(hand[-1, :3, 3] - p_end) <= 0.001
    assert all(np.allclose(h[:3, :3], T[:3, :3], atol=2e-3) for h in hand)


def test_timed_line_is_not_bent(planner, params, line):
    T, p_end, plan = line
    traj = time_smooth_path(plan.waypoints, params)
    hand = np.array([planner.kin.fk(q)[:3, 3] for q in traj.positions])
    assert distance_to_line(hand, T[:3, 3], p_end).max() <= 0.001
    assert np.array_equal(traj.start, plan.waypoints[0]) and np.array_equal(traj.end, plan.waypoints[-1])


def check_limits(traj, params):
    v, a, _ = scaled_limits(params)
    assert np.all(np.diff(traj.times_s) > 0)
    assert np.all(np.abs(traj.velocities) <= v * (1 + 1e-6))
    assert np.all(np.abs(traj.accelerations) <= a * (1 + 1e-6))
    assert np.allclose(traj.velocities[[0, -1]], 0, atol=1e-9)
    # Finite differences of the sent positions agree with the sent velocities.
    fd = np.diff(traj.positions, axis=0) / np.diff(traj.times_s)[:, None]
    assert np.all(np.abs(fd) <= v * 1.02)


def test_smooth_timing_within_limits(params, line):
    check_limits(time_smooth_path(line[2].waypoints, params), params)


def test_joint_path_timing_stops_at_corners(params):
    wp = np.array([[0, 0, 0, -1.5, 0, 1.5, 0], [0.5, 0.2, 0, -1.5, 0, 1.5, 0],
                   [0.5, 0.2, 0.4, -1.2, 0, 1.5, 0.3]], dtype=float)
    traj = time_joint_path(wp, params)
    check_limits(traj, params)
    corner = np.where(np.all(np.isclose(traj.positions, wp[1]), axis=1))[0]
    assert len(corner) == 1 and np.allclose(traj.velocities[corner[0]], 0, atol=1e-9)
    # between corners the motion is exactly on the straight joint segment
    seg = traj.positions[: corner[0] + 1]
    u = (wp[1] - wp[0]) / np.linalg.norm(wp[1] - wp[0])
    rel = seg - wp[0]
    assert np.allclose(rel - np.outer(rel @ u, u), 0, atol=1e-12)


def test_line_rejects_jump_and_collision(planner, params, line):
    T, p_end, plan = line
    strict = params.with_overrides(max_joint_jump_rad=1e-4)
    world = CollisionWorld(planner.robot, None, None)
    jump = plan_cartesian_line(planner.kin, planner.ik, world, plan.waypoints[0], p_end,
                               T[:3, :3], strict)
    assert not jump.ok and "joint jump" in jump.reason
    mid = (T[:3, 3] + p_end) / 2 + T[:3, :3] @ np.array([0, 0, 0.105])  # fingertip midway
    blob = mid + np.random.default_rng(0).uniform(-0.01, 0.01, (200, 3))
    scene = SceneCloud(blob, params)
    blocked = CollisionWorld(planner.robot, scene.full_octree, make_octree(scene.points, 0.005))
    hit = plan_cartesian_line(planner.kin, planner.ik, blocked, plan.waypoints[0], p_end,
                              T[:3, :3], params)
    assert not hit.ok and "collision at waypoint" in hit.reason


class BetweenTwoWaypoints:
    """Blocks only the states strictly between two given joint states."""

    def __init__(self, a, b, reach_m):
        self.a, self.b, self.reach_m = a, b, reach_m

    def collides(self, q) -> bool:
        d = self.b - self.a
        t = float((q - self.a) @ d / (d @ d))
        return 0.0 < t < 1.0 - 1e-9 and np.linalg.norm(self.a + t * d - q) < 1e-9

    def explain(self, q) -> str:
        return "between waypoints 3 and 4"


def test_line_checks_between_its_waypoints(planner, params, line):
    """The arm moves farther than the hand's 5 mm between two waypoints, so the line checks
    states between them too: an obstacle there, and at neither waypoint, is found."""
    T, p_end, plan = line
    a, b = plan.waypoints[3], plan.waypoints[4]
    world = BetweenTwoWaypoints(a, b, planner.robot.reach_m)
    assert segment_steps(world, a, b, params.cartesian_step_m) > 1
    assert not world.collides(a) and not world.collides(b)
    hit = plan_cartesian_line(planner.kin, planner.ik, world, plan.waypoints[0], p_end,
                              T[:3, :3], params)
    assert not hit.ok and "collision at waypoint 4" in hit.reason, hit.reason


def test_line_positions_spacing():
    pts = line_positions(np.zeros(3), np.array([0.0, 0.0, 0.05]), 0.005)
    assert len(pts) == 11 and np.allclose(pts[-1], [0, 0, 0.05])
