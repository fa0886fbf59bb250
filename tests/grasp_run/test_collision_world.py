"""Planning world: self-collision, table, cloud octrees, the allowed grasp region, the carried object."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from grasp_harness import scenes
from grasp_run.cartesian import plan_cartesian_line
from grasp_run.collision_world import RobotCollisionModel, SceneCloud, candidate_worlds
from grasp_run.grasp_pose import prepare
from tests.grasp_run.conftest import top_candidate


def worlds_for(planner, params, obj_pts, closing=(0, 1, 0), center=(0.45, 0.0), height=0.04):
    q0 = planner.kin.config.observation_q
    scene = SceneCloud(np.vstack([scenes.table(), obj_pts]), params, planner.robot, q0)
    geo, _ = prepare(top_candidate(center, height, closing), params)
    worlds = candidate_worlds(planner.robot, scene, geo)
    q_grasp = planner.ik.solve(geo.pose(geo.hand_R, geo.grasp_pos), [q0])[0]
    return scene, geo, worlds, q_grasp


def test_observation_pose_is_free_and_table_is_a_box(planner, params, seed_cloud):
    q0 = planner.kin.config.observation_q
    scene = SceneCloud(seed_cloud, params, planner.robot, q0)
    assert np.all(scene.points[:, 2] > params.table_z_m + params.table_clearance_m)
    geo, _ = prepare(top_candidate((0.5, 0.0), 0.06), params)
    w = candidate_worlds(planner.robot, scene, geo)
    assert not w.free.collides(q0)
    # Hand pushed 5 cm into the table beside the objects: the table box catches it.
    geo_low, _ = prepare(top_candidate((0.40, 0.25), -0.05), params)
    q_low = planner.ik.solve(geo_low.pose(geo_low.hand_R, geo_low.grasp_pos), [q0])[0]
    assert "table" in w.free.explain(q_low)


def test_self_collision_detected_and_adjacent_links_excluded(planner):
    r = planner.robot
    names = {(r.names[i], r.names[j]) for i, j in r.self_pairs}
    assert ("panda_link1", "panda_link2") not in names          # adjacent
    assert ("panda_hand", "panda_leftfinger") not in names      # parent/child
    assert ("panda_leftfinger", "panda_rightfinger") not in names  # siblings on the hand
    assert ("panda_link0", "panda_hand") in names
    world = candidate_worlds(r, SceneCloud(np.zeros((0, 3)), planner.params), prepare(
        top_candidate((0.5, 0), 0.04), planner.params)[0]).free
    q_fold = np.array([0.0, -1.76, 0.0, -3.07, 0.0, 0.5, 0.0])  # elbow folded onto the base
    assert world.collides(q_fold)
    assert "panda_link" in world.explain(q_fold)


@pytest.mark.parametrize("yaw", [0.0, 0.5])
def test_fingers_allowed_only_inside_their_own_grasp_region(planner, params, yaw):
    """A 76 mm wide box fills the 80 mm opening: the octree cells of its faces touch the
    fingers, so the plain world reports a collision; the approach world allows the hand its
    own region. A 90 mm box is wider than the opening: the fingers are in it, rejected."""
    axis = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    fits = scenes.box((0.45, 0.0), (0.03, 0.076, 0.04), rot_z=yaw, step=0.001, side_step=0.002)
    _, _, w, q = worlds_for(planner, params, fits, axis)
    assert w.free.collides(q) and not w.approach.collides(q)
    too_wide = scenes.box((0.45, 0.0), (0.03, 0.09, 0.04), rot_z=yaw, step=0.001, side_step=0.002)
    _, _, w, q = worlds_for(planner, params, too_wide, axis)
    assert "finger" in w.approach.explain(q)


def test_region_does_not_excuse_the_rest_of_the_cloud(planner, params):
    """A stray point inside the finger's body, beside the opening: still a collision."""
    obj = scenes.box((0.45, 0.0), (0.03, 0.05, 0.04))
    _, geo, w, q = worlds_for(planner, params, obj)
    left = planner.kin.fk(q, "panda_leftfinger")
    stray = left[:3, :3] @ np.array([0.0, 0.012, 0.03]) + left[:3, 3]  # inside the finger pad
    _, _, w2, q2 = worlds_for(planner, params, np.vstack([obj, stray[None]]))
    assert not w.approach.collides(q)
    assert "finger" in w2.approach.explain(q2)


def test_carried_object_checked_during_lift(planner, params):
    """A 140 mm bar held in the middle; a shelf 3 cm above its free end. Lifting with the
    object as a static obstacle misses it; the lift world carries the bar and stops."""
    bar = scenes.box((0.45, 0.0), (0.14, 0.03, 0.04))
    u, v = np.meshgrid(np.arange(0.50, 0.53, 0.003), np.arange(-0.015, 0.015, 0.003))
    shelf = np.c_[u.ravel(), v.ravel(), np.full(u.size, 0.27)]
    _, geo, w, q = worlds_for(planner, params, np.vstack([bar, shelf]))
    w.carry(planner.kin.fk(q))
    lift = plan_cartesian_line(planner.kin, planner.ik, w.lift, q, geo.lift_pos, geo.hand_R,
                               params, "lift")
    assert not lift.ok and "carried object" in lift.reason
    _, geo, w, q = worlds_for(planner, params, bar)
    w.carry(planner.kin.fk(q))
    assert plan_cartesian_line(planner.kin, planner.ik, w.lift, q, geo.lift_pos, geo.hand_R,
                               params, "lift").ok


def test_small_fragment_next_to_the_object_is_carried_not_hit(planner, params):
    """A few stray points 22 mm above the bar, not connected to it (a depth-edge speck, or a
    sliver of a hidden surface): they travel with the bar instead of blocking every LIFT."""
    bar = scenes.box((0.45, 0.0), (0.14, 0.03, 0.04))
    u, v = np.meshgrid(np.arange(0.50, 0.507, 0.003), np.arange(-0.003, 0.004, 0.003))
    speck = np.c_[u.ravel(), v.ravel(), np.full(u.size, 0.262)]
    scene, geo, w, q = worlds_for(planner, params, np.vstack([bar, speck]))
    in_speck = scene.points[:, 2] > 0.25
    assert in_speck.any() and not np.isin(scene.labels[in_speck], scene.labels[~in_speck]).any()
    w.carry(planner.kin.fk(q))
    assert plan_cartesian_line(planner.kin, planner.ik, w.lift, q, geo.lift_pos, geo.hand_R,
                               params, "lift").ok


def test_self_filter_drops_points_on_the_robot(planner, params):
    q0 = planner.kin.config.observation_q
    tip = planner.kin.fk(q0, "panda_leftfinger")[:3, 3]
    scene = SceneCloud(np.array([tip, [0.6, 0.2, 0.3]]), params, planner.robot, q0)
    assert len(scene.points) == 1


def test_scene_cloud_drops_nan_and_keeps_one_point_per_voxel(planner, params):
    pts = np.array([[0.6, 0.2, 0.3], [0.601, 0.2, 0.3], [np.nan, 0, 0], [0.62, 0.2, 0.3]])
    scene = SceneCloud(pts, params, planner.robot, planner.kin.config.observation_q)
    np.testing.assert_array_equal(scene.points, pts[[0, 3]])


def test_joint_reach_bounds_how_far_every_link_moves(planner):
    """No corner of any link's box moves farther than sum(reach_m * |dq|), on 200 random
    joint steps within the limits, and the bound is not slack by more than 3x."""
    r = planner.robot
    rng = np.random.default_rng(3)
    lo, hi = planner.kin.model.lowerPositionLimit[:7], planner.kin.model.upperPositionLimit[:7]
    worst = 0.0
    for _ in range(200):
        a = rng.uniform(lo, hi)
        b = np.clip(a + rng.uniform(-0.2, 0.2, 7), lo, hi)
        qa, qb = planner.kin.full_q(a), planner.kin.full_q(b)
        moved = max(np.linalg.norm(r.link_corners(i, qb) - r.link_corners(i, qa), axis=1).max()
                    for i in range(r.n_robot))
        bound = float(np.abs(b - a) @ r.reach_m)
        assert moved <= bound + 1e-9
        worst = max(worst, moved / bound)
    assert worst > 1 / 3


def _finger_gap_m(robot: RobotCollisionModel, q: np.ndarray) -> float:
    """The fingers' height above the table itself at q, fingers open [m]."""
    gm, data = robot.base, robot.model.createData()
    gd = gm.createData()
    pin.computeDistances(robot.model, data, gm, gd, np.concatenate([q, [0.04, 0.04]]))
    raised = robot.params.hand_table_clearance_m
    return min(res.min_distance + raised for pair, res in zip(gm.collisionPairs, gd.distanceResults)
               if pair.second == robot.hand_table_id and "finger" in robot.names[pair.first])


def test_the_hand_keeps_its_clearance_above_the_table(planner, params):
    """Fingertips 0.5 mm above the table: in collision for the hand's 1 mm clearance, free
    without it; 3 mm above: free either way. The arm links meet the table itself."""
    assert params.hand_table_clearance_m == pytest.approx(0.001)
    loose = RobotCollisionModel(planner.kin, replace(params, hand_table_clearance_m=0.0))
    strict = planner.robot
    q0 = planner.kin.config.observation_q
    empty = SceneCloud(np.zeros((0, 3)), params)

    def pose_with_gap(gap_m: float) -> np.ndarray:
        height = 0.03
        for _ in range(3):   # the gap follows the grasp height one to one (a top grasp)
            geo, _ = prepare(top_candidate((0.45, 0.05), height), params)
            q = planner.ik.solve(geo.pose(geo.hand_R, geo.grasp_pos), [q0])[0]
            height -= _finger_gap_m(strict, q) - gap_m
        assert _finger_gap_m(strict, q) == pytest.approx(gap_m, abs=2e-4)
        return q

    geo, _ = prepare(top_candidate((0.45, 0.05), 0.03), params)
    for gap_m, strict_free in ((0.0005, False), (0.003, True)):
        q = pose_with_gap(gap_m)
        assert not candidate_worlds(loose, SceneCloud(np.zeros((0, 3)), params), geo).approach.collides(q)
        world = candidate_worlds(strict, empty, geo).approach
        assert world.collides(q) != strict_free, (gap_m, world.explain(q))
        if not strict_free:
            assert "finger" in world.explain(q) and "hand_table_clearance_m" in world.explain(q)
