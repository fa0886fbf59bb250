"""OMPL RRTConnect free motion: direct when possible, around obstacles otherwise, verified."""

import numpy as np

from grasp_run.collision_world import candidate_worlds
from grasp_run.free_motion import _bisection_order, plan_free_motion, segment_valid
from grasp_run.grasp_pose import prepare
from grasp_run.screening import Snapshot
from tests.executor import scenes
from tests.executor.conftest import top_candidate


def joint_box_obstacle(q):
    """A slab in joint space: joints 1 and 2 may not be near 0 together."""
    return abs(q[0]) < 0.3 and abs(q[1]) < 0.6


def test_direct_segment_when_free(params):
    a = np.array([-0.5, -0.5, -0.5, -1.5, -0.5, 1.5, -0.5])
    b = a + 0.1
    plan = plan_free_motion(a, b, lambda q: False, params)
    assert plan.ok and len(plan.waypoints) == 2


def test_goes_around_a_joint_space_obstacle(params):
    a = np.array([-1.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    b = a.copy()
    b[0] = 1.0
    plan = plan_free_motion(a, b, joint_box_obstacle, params)
    assert plan.ok, plan.reason
    assert np.array_equal(plan.waypoints[0], a) and np.array_equal(plan.waypoints[-1], b)
    for p, q in zip(plan.waypoints[:-1], plan.waypoints[1:]):
        assert segment_valid(joint_box_obstacle, p, q, params.free_plan_verify_step_rad)


def test_invalid_start_or_goal_reported(params):
    a = np.array([0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    b = a + 0.5
    assert "start state in collision" in plan_free_motion(a, b, joint_box_obstacle, params).reason
    assert "goal state in collision" in plan_free_motion(b, a, joint_box_obstacle, params).reason
    far = a.copy()
    far[3] = 0.5
    assert "outside the joint limits" in plan_free_motion(a, far, lambda q: False, params).reason


def test_over_a_wall_on_the_robot(planner, params):
    cloud, cube, start = scenes.wall_scene()
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = start["position"]
    q_start = planner.ik.solve(T, [planner.kin.config.observation_q])[0]
    c = top_candidate(cube["center"], 0.04)
    geo, _ = prepare(c, params)
    w = candidate_worlds(planner.robot, planner.scene(Snapshot(cloud, q_start, [c])), geo)
    q_hover = planner.ik.solve(geo.pose(geo.hand_R, geo.hover_pos), [q_start])[0]
    assert not segment_valid(w.free.collides, q_start, q_hover, params.free_plan_verify_step_rad)
    plan = plan_free_motion(q_start, q_hover, w.free.collides, params)
    assert plan.ok, plan.reason
    for p, q in zip(plan.waypoints[:-1], plan.waypoints[1:]):
        assert segment_valid(w.free.collides, p, q, 0.01)


def test_bisection_order_covers_all():
    for n in (1, 2, 7, 16):
        order = _bisection_order(n)
        assert sorted(order) == list(range(1, n + 1)) and order[0] == n
