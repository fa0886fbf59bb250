"""OMPL RRTConnect free motion: direct when possible, around obstacles otherwise, verified."""

import numpy as np

from grasp_run.collision_world import candidate_worlds
from grasp_run.free_motion import _bisection_order, plan_free_motion, segment_steps, segment_valid
from grasp_run.grasp_pose import prepare
from grasp_run.screening import Snapshot
from tests.executor import scenes
from tests.executor.conftest import top_candidate


class JointBox:
    """A slab in joint space (joints 1 and 2 may not be near 0 together); every joint moves
    robot points 1 m per radian, and clearance is the slab grown by 0.01 rad."""

    reach_m = np.ones(7)

    def __init__(self, grow_rad: float = 0.01):
        self.grow_rad = grow_rad

    def collides(self, q) -> bool:
        return abs(q[0]) < 0.3 and abs(q[1]) < 0.6

    def too_close(self, q) -> bool:
        return abs(q[0]) < 0.3 + self.grow_rad and abs(q[1]) < 0.6 + self.grow_rad


class Empty(JointBox):
    def collides(self, q) -> bool:
        return False

    too_close = collides


def test_direct_segment_when_free(params):
    a = np.array([-0.5, -0.5, -0.5, -1.5, -0.5, 1.5, -0.5])
    b = a + 0.1
    plan = plan_free_motion(a, b, Empty(), params)
    assert plan.ok and len(plan.waypoints) == 2


def test_goes_around_a_joint_space_obstacle(params):
    a = np.array([-1.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    b = a.copy()
    b[0] = 1.0
    box = JointBox()
    plan = plan_free_motion(a, b, box, params)
    assert plan.ok, plan.reason
    assert np.array_equal(plan.waypoints[0], a) and np.array_equal(plan.waypoints[-1], b)
    for p, q in zip(plan.waypoints[:-1], plan.waypoints[1:]):
        assert segment_valid(box, p, q, params.free_plan_verify_step_m, (a, b))


def test_a_segment_that_grazes_between_checks_is_refused(params):
    """The segment cuts the slab's corner for a quarter of its length. Checked 0.02 m of
    motion apart the samples straddle the cut; their clearance (0.01) still catches it."""
    a = np.array([-0.31, 0.585, 0.0, -1.5, 0.0, 1.5, 0.0])
    b = np.array([-0.29, 0.605, 0.0, -1.5, 0.0, 1.5, 0.0])
    box = JointBox()
    assert box.collides(a + (b - a) * 0.6)
    assert segment_steps(box, a, b, 0.02) == 2
    assert not any(box.collides(a + (b - a) * t) for t in (0.5, 1.0))
    assert not segment_valid(box, a, b, 0.02)
    assert plan_free_motion(a, b, box, params).reason != "ok (direct)"


def test_the_ends_need_only_be_collision_free(params):
    """A start resting 5 mrad from the slab (inside its clearance) can still leave it."""
    a = np.array([0.305, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    b = np.array([0.8, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    box = JointBox()
    assert box.too_close(a) and not box.collides(a)
    plan = plan_free_motion(a, b, box, params)
    assert plan.ok, plan.reason


def test_invalid_start_or_goal_reported(params):
    a = np.array([0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    b = a + 0.5
    assert "start state in collision" in plan_free_motion(a, b, JointBox(), params).reason
    assert "goal state in collision" in plan_free_motion(b, a, JointBox(), params).reason
    far = a.copy()
    far[3] = 0.5
    assert "outside the joint limits" in plan_free_motion(a, far, Empty(), params).reason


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
    assert not segment_valid(w.free, q_start, q_hover, params.free_plan_verify_step_m)
    plan = plan_free_motion(q_start, q_hover, w.free, params)
    assert plan.ok, plan.reason
    # Ten times finer than planned, with no clearance: nothing touches.
    for p, q in zip(plan.waypoints[:-1], plan.waypoints[1:]):
        n = segment_steps(w.free, p, q, params.free_plan_verify_step_m / 10)
        assert not any(w.free.collides(p + (q - p) * (i / n)) for i in range(1, n + 1))


def test_bisection_order_covers_all():
    for n in (1, 2, 7, 16):
        order = _bisection_order(n)
        assert sorted(order) == list(range(1, n + 1)) and order[0] == n
