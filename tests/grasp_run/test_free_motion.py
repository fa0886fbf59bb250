"""OMPL RRTConnect free motion: direct when possible, around obstacles otherwise, verified."""

import numpy as np
import pytest

from grasp_harness import scenes
from grasp_run.collision_world import CollisionWorld, candidate_worlds, make_octree
from grasp_run.free_motion import EscapeZone, _bisection_order, plan_free_motion, segment_clear, segment_steps
from grasp_run.grasp_pose import prepare
from grasp_run.snapshot import Snapshot
from tests.grasp_run.conftest import top_candidate


class JointBox:
    """A slab in joint space (joints 1 and 2 may not be near 0 together); every joint moves
    robot points 1 m per radian, and clearance is the slab grown by grow_rad."""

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
        assert segment_clear(box, p, q, params.free_plan_verify_step_m)


def test_a_segment_that_grazes_between_checks_is_refused(params):
    """The segment cuts the slab's corner between two samples 20 mm of motion apart: plain
    checks there would pass it, the samples' clearance (10 mm) does not."""
    a = np.array([-0.337, 0.561, 0.0, -1.5, 0.0, 1.5, 0.0])
    b = np.array([-0.277, 0.621, 0.0, -1.5, 0.0, 1.5, 0.0])
    step = params.free_plan_verify_step_m
    box = JointBox(grow_rad=step / 2)
    n = segment_steps(box, a, b, step)
    assert n == 6 and box.collides(a + (b - a) * 0.63)
    assert not any(box.collides(a + (b - a) * (i / n)) for i in range(n + 1))
    assert not box.too_close(a) and not box.too_close(b)
    assert segment_clear(box, a, b, step) is False
    assert plan_free_motion(a, b, box, params).reason != "ok (direct)"


@pytest.mark.parametrize("leave", [True, False])
def test_the_arm_may_leave_or_reach_a_state_close_to_something(params, leave):
    """A start (or goal) 5 mrad from a slab whose clearance reaches 0.1 rad out: the first
    (last) 10 samples of the way are close, and that is allowed within the escape zone only."""
    near = np.array([0.305, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    far = np.array([0.8, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    box = JointBox(grow_rad=0.1)
    a, b = (near, far) if leave else (far, near)
    assert box.too_close(near) and not box.collides(near)
    plan = plan_free_motion(a, b, box, params)
    assert plan.ok and plan.reason == "ok (direct)", plan.reason
    step = params.free_plan_verify_step_m
    assert segment_clear(box, a, b, step) is False
    zone = EscapeZone((near,), params.free_plan_escape_m)
    assert segment_clear(box, a, b, step, zone)
    assert segment_clear(box, a, b, step, EscapeZone((near,), 0.05)) is False  # 0.1 m close


def test_closeness_may_come_back_inside_the_escape_zone(params):
    """Out of the clearance and back into it, all within the escape zone of a close start:
    the way RRTConnect explores there, so the verification must accept it too."""
    near = np.array([0.305, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    out = np.array([0.45, 0.02, 0.0, -1.5, 0.0, 1.5, 0.0])
    back = np.array([0.35, 0.05, 0.0, -1.5, 0.0, 1.5, 0.0])
    box, step = JointBox(grow_rad=0.1), params.free_plan_verify_step_m
    assert box.too_close(near) and not box.too_close(out) and box.too_close(back)
    zone = EscapeZone((near,), params.free_plan_escape_m)
    assert segment_clear(box, near, out, step, zone) and segment_clear(box, out, back, step, zone)
    assert segment_clear(box, out, back, step) is False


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
    zone = EscapeZone(tuple(q for q in (q_start, q_hover) if w.free.too_close(q)),
                      params.free_plan_escape_m)
    assert not segment_clear(w.free, q_start, q_hover, params.free_plan_verify_step_m, zone)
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


def test_reset_from_fingers_around_an_object(planner, params):
    """After a failed close the open fingers stand around the object, closer to it than the
    clearance; the reset to the observation pose still plans (leaving it is allowed) and
    touches nothing, checked ten times finer than planned."""
    cube = scenes.box((0.45, 0.0), (0.04, 0.04, 0.04))
    cloud = np.vstack([scenes.remove_under(scenes.table(), (0.45, 0.0), 0.02), cube])
    geo, _ = prepare(top_candidate((0.45, 0.0), 0.03, closing=(1, 0, 0)), params)
    q_grasp = planner.ik.solve(geo.pose(geo.hand_R, geo.grasp_pos),
                               [planner.kin.config.observation_q])[0]
    world = CollisionWorld(planner.robot, make_octree(cube, params.collision_voxel_m),
                           make_octree(cube, params.collision_voxel_m))
    assert world.too_close(q_grasp) and not world.collides(q_grasp)
    traj, why = planner.plan_to_joint_goal(cloud, q_grasp, planner.kin.config.observation_q,
                                           0.0)
    assert traj is not None, why
    step = params.free_plan_verify_step_m / 10
    for p, q in zip(traj.positions[:-1], traj.positions[1:]):
        n = segment_steps(world, p, q, step)
        assert not any(world.collides(p + (q - p) * (i / n)) for i in range(1, n + 1))
