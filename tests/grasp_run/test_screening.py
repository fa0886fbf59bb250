"""Candidate screening: score order, fall-back, per-candidate reasons, chained plans."""

import numpy as np
import pytest

from grasp_harness import scenes
from grasp_run.grasp_pose import GraspCandidateIn
from grasp_run.screening import Planner
from grasp_run.snapshot import Snapshot
from tests.grasp_run.conftest import top_candidate

FAR_CUBE = (1.10, 0.0)   # out of the Panda's reach (855 mm)


def with_params(planner: Planner, **overrides) -> Planner:
    """The shared planner's robot models with other parameters (building them costs seconds)."""
    other = Planner.__new__(Planner)
    other.__dict__.update(planner.__dict__)
    other.params = planner.params.with_overrides(**overrides)
    return other


@pytest.fixture(scope="module")
def scene_with_far_cube():
    return np.vstack([scenes.seed_scene(), scenes.box(FAR_CUBE, (0.04, 0.04, 0.04))])


def test_feasible_top1_selected_and_plans_chain(planner, seed_cloud):
    q0 = planner.kin.config.observation_q
    cand = top_candidate(scenes.CUBE50["center"], 0.05, (1, 0, 0), score=2.0, net=0.06)
    res = planner.select_candidate(Snapshot(seed_cloud, q0, [cand]))
    sel = res.selection
    assert sel is not None, res.report()
    assert sel.index == 0 and abs(sel.width_m - 0.05) <= 0.001
    assert sel.grip.contact_m == pytest.approx(sel.width_m / 2)
    # Each segment starts exactly where the previous one ends: the replay can check it.
    assert np.array_equal(sel.pre_grasp.start, q0)
    assert np.array_equal(sel.pre_grasp.end, sel.approach.start)
    assert np.array_equal(sel.approach.end, sel.lift.start)
    tip = planner.kin.fk(sel.approach.end)[:3, 3] + sel.geometry.approach * 0.105
    assert np.linalg.norm(tip - (cand.t + cand.R[:, 0] * cand.depth_m)) <= 0.001
    lift_pos = planner.kin.fk(sel.lift.end)[:3, 3]
    assert np.linalg.norm(lift_pos - sel.geometry.lift_pos) <= 0.001
    assert res.records[0].stage == "selected"


def test_unreachable_top1_falls_back(planner, scene_with_far_cube):
    q0 = planner.kin.config.observation_q
    cands = [top_candidate(FAR_CUBE, 0.04, score=3.0),
             top_candidate(scenes.CUBE40["center"], 0.04, score=1.0)]
    res = planner.select_candidate(Snapshot(scene_with_far_cube, q0, cands))
    assert res.selection is not None and res.selection.index == 1, res.report()
    assert res.records[0].stage == "hover" and "IK" in res.records[0].reason
    assert res.records[0].width.ok  # its width was measurable: reach is what failed


def test_every_candidate_fails_with_its_own_stage(planner, scene_with_far_cube):
    q0 = planner.kin.config.observation_q
    # A 140 mm bar held in its middle, a small shelf 3 cm above one free end: only the
    # carried bar meets the shelf during LIFT.
    bar = scenes.box((0.38, 0.22), (0.14, 0.03, 0.04))
    shelf_u, shelf_v = np.meshgrid(np.arange(0.43, 0.46, 0.003), np.arange(0.205, 0.235, 0.003))
    shelf = np.c_[shelf_u.ravel(), shelf_v.ravel(), np.full(shelf_u.size, 0.27)]
    # A 30 mm post right where a finger of a grasp on the 40 mm cube comes down, at any depth.
    cx, cy = scenes.CUBE40["center"]
    post = scenes.box((cx, cy + 0.048), (0.012, 0.012, 0.035))
    cloud = np.vstack([scene_with_far_cube, bar, shelf, post])
    bad_R = GraspCandidateIn(np.full((3, 3), np.nan), np.array([0.5, 0, 0.3]), 0.02, 0.05, 5.0)
    cands = [
        bad_R,                                                             # orientation
        top_candidate((0.30, 0.25), 0.10, score=4.0),                      # width: nothing there
        top_candidate(FAR_CUBE, 0.04, score=3.0),                          # hover: out of reach
        top_candidate(scenes.CUBE40["center"], 0.04, score=2.0),           # approach: finger, post
        top_candidate((0.38, 0.22), 0.04, score=1.0),                      # lift: shelf above
    ]
    snap = Snapshot(cloud, q0, cands)
    res = planner.select_candidate(snap)
    assert res.selection is None, res.report()
    stages = [r.stage for r in res.records]
    assert stages == ["orientation", "width", "hover", "approach", "lift"], res.report()
    assert all(r.reason for r in res.records)
    assert "collision" in res.records[3].reason and "finger" in res.records[3].reason
    # tried down to min_depth_m; a vertical approach is not turned
    assert f"depth backed off 20 -> {planner.params.min_depth_m * 1e3:.0f} mm" in res.records[3].reason
    assert "towards vertical" not in res.records[3].reason
    assert "carried object" in res.records[4].reason
    report = res.report()
    assert "no feasible candidate" in report and report.count("\n#") == 5
    assert np.array_equal(snap.q_start, q0)  # nothing was planned to move, nothing moved


def test_max_candidates_limits_the_search(planner, scene_with_far_cube):
    q0 = planner.kin.config.observation_q
    cands = [top_candidate(FAR_CUBE, 0.04, score=3.0),
             top_candidate(scenes.CUBE40["center"], 0.04, score=1.0)]
    one = with_params(planner, max_candidates=1)
    res = one.select_candidate(Snapshot(scene_with_far_cube, q0, cands))
    assert res.selection is None and len(res.records) == 1


def test_depth_ladder_steps_down_and_ends_at_the_minimum(planner):
    from grasp_run.screening import depth_ladder

    params = planner.params.with_overrides(depth_backoff_step_m=0.01, min_depth_m=0.005)
    assert np.allclose(depth_ladder(0.04, params), [0.04, 0.03, 0.02, 0.01, 0.005])
    assert np.allclose(depth_ladder(0.01, params), [0.01, 0.005])
    assert np.allclose(depth_ladder(0.005, params), [0.005])
    on_grid = params.with_overrides(min_depth_m=0.01)
    assert np.allclose(depth_ladder(0.04, on_grid), [0.04, 0.03, 0.02, 0.01])


def test_deep_top_grasp_backs_off_until_the_palm_clears(planner, seed_cloud):
    """At depth 40 mm the palm hangs 6 mm above the 50 mm cube's top, within a voxel of it;
    the same contact held shallower is planned instead, and the record says so."""
    q0 = planner.kin.config.observation_q
    cand = top_candidate(scenes.CUBE50["center"], 0.05, (1, 0, 0), depth=0.04)
    res = planner.select_candidate(Snapshot(seed_cloud, q0, [cand]))
    assert res.selection is not None, res.report()
    assert res.selection.geometry.depth_m < 0.04
    assert "depth backed off 40 ->" in res.records[0].reason, res.report()


def test_grasp_on_a_flat_object_backs_off_until_the_fingertips_clear_the_table(planner):
    """A 15 mm tall box, approached 20 deg off vertical as the network proposes on flat
    objects: at 10 mm the lower fingertip corner reaches the table; at min_depth_m it clears."""
    flat = (0.45, -0.15)
    cloud = np.vstack([scenes.remove_under(scenes.table(), flat, 0.03),
                       scenes.box(flat, (0.05, 0.04, 0.015))])
    tilt = np.radians(20)   # about the closing axis (world y): the approach leans towards -x
    Ry = np.array([[np.cos(tilt), 0, np.sin(tilt)], [0, 1, 0], [-np.sin(tilt), 0, np.cos(tilt)]])
    R = Ry @ scenes.top_grasp_R((0, 1, 0))
    t = np.array([flat[0], flat[1], scenes.TABLE_Z + 0.014])
    cand = GraspCandidateIn(R, t, 0.01, 0.04, 1.0)
    q0 = planner.kin.config.observation_q
    refused = with_params(planner, min_depth_m=0.01, table_rise_max_m=0.0).select_candidate(
        Snapshot(cloud, q0, [cand]))
    res = with_params(planner, min_depth_m=0.005).select_candidate(Snapshot(cloud, q0, [cand]))
    assert refused.selection is None and "table" in refused.records[0].reason, refused.report()
    assert res.selection is not None, res.report()
    assert res.selection.geometry.depth_m == pytest.approx(0.005)
    assert "depth backed off 10 -> 5 mm" in res.records[0].reason


def test_tilts_turn_the_approach_to_vertical_about_the_closing_axis():
    from grasp_run.screening import tilts_towards_vertical

    lean = np.radians(41)   # about the closing axis (world y), leaning towards -x
    Ry = np.array([[np.cos(lean), 0, np.sin(lean)], [0, 1, 0], [-np.sin(lean), 0, np.cos(lean)]])
    R = Ry @ scenes.top_grasp_R((0, 1, 0))
    tilts = tilts_towards_vertical(R, 15.0)
    assert [round(a) for a, _ in tilts] == [15, 30, 41]
    for angle, T in tilts:
        assert np.allclose(T[:, 1], R[:, 1])                       # same closing line
        assert np.allclose(T.T @ T, np.eye(3)) and np.linalg.det(T) == pytest.approx(1.0)
        assert np.degrees(np.arccos(np.clip(T[:, 0] @ R[:, 0], -1, 1))) == pytest.approx(angle)
    assert np.allclose(tilts[-1][1][:, 0], [0, 0, -1], atol=1e-9)
    assert tilts_towards_vertical(R, 0.0) == []
    assert tilts_towards_vertical(scenes.top_grasp_R((0, 1, 0)), 15.0) == []   # already vertical
    # a closing axis with a vertical part: the most vertical approach it allows, not -z
    tilted_closing = Ry.T @ np.array([[1, 0, 0], [0, np.cos(0.3), -np.sin(0.3)], [0, np.sin(0.3), np.cos(0.3)]])
    last = tilts_towards_vertical(tilted_closing @ scenes.top_grasp_R((0, 1, 0)), 15.0)[-1][1]
    assert last[:, 0] @ last[:, 1] == pytest.approx(0.0, abs=1e-9) and last[2, 0] < -0.9


def test_a_leaning_grasp_on_a_plate_is_turned_upright_when_no_depth_clears_the_table(planner):
    """An 11 mm plate approached 50 deg off vertical: the lower finger meets the table at
    every depth down to min_depth_m (2 mm); turned about the closing axis towards vertical,
    the same contact clears the table by the hand's clearance, and the record says so.
    (At 10 mm upright, 2 mm deep, the fingertips would end 0.7 mm above the table: within
    hand_table_clearance_m.)"""
    flat = (0.45, -0.15)
    cloud = np.vstack([scenes.remove_under(scenes.table(), flat, 0.03),
                       scenes.box(flat, (0.05, 0.04, 0.011))])
    lean = np.radians(50)
    Ry = np.array([[np.cos(lean), 0, np.sin(lean)], [0, 1, 0], [-np.sin(lean), 0, np.cos(lean)]])
    cand = GraspCandidateIn(Ry @ scenes.top_grasp_R((0, 1, 0)),
                            np.array([flat[0], flat[1], scenes.TABLE_Z + 0.011]), 0.01, 0.04, 1.0)
    q0 = planner.kin.config.observation_q
    upright_off = with_params(planner, min_depth_m=0.002, tilt_step_deg=0.0)
    refused = upright_off.select_candidate(Snapshot(cloud, q0, [cand]))
    res = with_params(planner, min_depth_m=0.002, tilt_step_deg=15.0).select_candidate(
        Snapshot(cloud, q0, [cand]))
    assert refused.selection is None and "table" in refused.records[0].reason, refused.report()
    assert res.selection is not None, res.report()
    assert "towards vertical" in res.records[0].reason, res.report()
    approach = res.selection.candidate.R[:, 0]
    assert approach[2] < -np.cos(lean) - 0.1                      # more upright than proposed
    assert np.allclose(res.selection.candidate.R[:, 1], cand.R[:, 1])


def plate_snapshot(planner, height_m: float) -> Snapshot:
    """An upright top grasp 1.5 mm under the top of a 50 x 40 mm plate height_m tall."""
    flat = (0.45, -0.15)
    cloud = np.vstack([scenes.remove_under(scenes.table(), flat, 0.03),
                       scenes.box(flat, (0.05, 0.04, height_m))])
    cand = top_candidate(flat, height_m - 0.0015, depth=0.01)
    return Snapshot(cloud, planner.kin.config.observation_q, [cand])


def test_a_grasp_on_a_thin_plate_is_raised_until_the_fingers_clear_the_table(planner):
    """On a 9 mm plate the fingers, 7 mm past the fingertip point, meet the table even at
    min_depth_m; raised a few mm they clear it with the pads still on the plate's side."""
    snap = plate_snapshot(planner, 0.009)
    refused = with_params(planner, table_rise_max_m=0.0).select_candidate(snap)
    assert refused.selection is None and "table" in refused.records[0].reason, refused.report()
    res = planner.select_candidate(snap)
    assert res.selection is not None, res.report()
    geo = res.selection.geometry
    assert geo.depth_m == pytest.approx(planner.params.min_depth_m)
    assert 0.0 < geo.rise_m <= planner.params.table_rise_max_m
    assert "hand raised" in res.records[0].reason, res.report()
    tcp_z = planner.kin.fk(res.selection.approach.end)[2, 3] - 0.105   # upright: hand z is down
    assert tcp_z == pytest.approx(geo.contact[2] - geo.depth_m + geo.rise_m, abs=1e-3)
    capped = with_params(planner, table_rise_max_m=geo.rise_m - 0.001).select_candidate(snap)
    assert capped.selection is None and "table_rise_max_m" in capped.records[0].reason


def test_a_raised_grasp_whose_pads_miss_the_plate_is_refused_with_the_shallowest_reason(planner):
    """Raised clear of the table the pads hold about 7 mm of the 9 mm plate: asked for 9 mm,
    the raised grasp is not kept, and the record keeps the approach's table collision."""
    res = with_params(planner, table_rise_min_cover_m=0.009).select_candidate(
        plate_snapshot(planner, 0.009))
    assert res.selection is None, res.report()
    rec = res.records[0]
    assert rec.stage == "approach" and "table" in rec.reason, res.report()
    assert "raised" in rec.reason and "table_rise_min_cover_m" in rec.reason, res.report()


def test_a_grasp_off_the_middle_of_its_width_is_centred_before_planning(planner, seed_cloud):
    """A contact 12 mm off the 50 mm cube's middle along the closing axis: the plan is made
    for the contact moved to the middle, the record says by how much; centre_on_width off:
    planned where proposed."""
    q0 = planner.kin.config.observation_q
    cx, cy = scenes.CUBE50["center"]
    cand = top_candidate((cx + 0.012, cy), 0.05, (1, 0, 0), score=2.0, net=0.06)
    res = planner.select_candidate(Snapshot(seed_cloud, q0, [cand]))
    sel = res.selection
    assert sel is not None, res.report()
    assert sel.candidate.t[0] == pytest.approx(cx, abs=0.001)
    assert sel.candidate.t[1] == pytest.approx(cand.t[1]) and sel.candidate.t[2] == pytest.approx(cand.t[2])
    assert sel.geometry.contact == pytest.approx(sel.candidate.t)
    assert abs(sel.width_m - 0.05) <= 0.001
    assert "centred -12.0 mm along the closing axis" in res.records[0].line(), res.report()
    as_proposed = with_params(planner, centre_on_width=False).select_candidate(
        Snapshot(seed_cloud, q0, [cand]))
    assert as_proposed.selection is not None, as_proposed.report()
    assert np.array_equal(as_proposed.selection.candidate.t, cand.t)
    assert "centred" not in as_proposed.records[0].line()
