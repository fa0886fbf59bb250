"""table_rise: how far the hand backs off for the fingers to clear the table, and how much of
a flat object the raised pads still cover."""

import numpy as np
import pytest

from grasp_harness import scenes
from grasp_run.grasp_pose import GraspCandidateIn, prepare
from grasp_run.table_rise import TABLE_RISE_MARGIN_M, finger_bottom_z, pad_cover_m, table_rise_m
from tests.grasp_run.conftest import top_candidate

PLATE = (0.45, -0.15)


def leaning(deg: float) -> np.ndarray:
    """A top grasp closing along world y, its approach turned deg about that axis."""
    t = np.radians(deg)
    Ry = np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
    return Ry @ scenes.top_grasp_R((0, 1, 0))


def test_upright_fingers_end_finger_tip_z_below_the_hand(planner):
    env = planner.robot.envelope
    geo, _ = prepare(top_candidate(PLATE, 0.009, depth=0.002), planner.params)
    assert finger_bottom_z(geo, env) == pytest.approx(geo.grasp_pos[2] - env.finger_tip_z, abs=1e-6)
    # the fingers reach past the fingertip point (contact + depth) that the depth places
    assert 0.005 < env.finger_tip_z - 0.105 < 0.010


def test_rise_is_what_the_table_asks_for_along_the_approach(planner):
    env, params = planner.robot.envelope, planner.params
    clear_z = params.table_z_m + params.hand_table_clearance_m + TABLE_RISE_MARGIN_M
    high, _ = prepare(top_candidate(PLATE, 0.04, depth=0.002), params)
    assert table_rise_m(high, env, params) == 0.0
    low, _ = prepare(top_candidate(PLATE, 0.008, depth=0.002), params)
    rise = table_rise_m(low, env, params)
    assert rise == pytest.approx(clear_z - finger_bottom_z(low, env))
    raised, _ = prepare(top_candidate(PLATE, 0.008, depth=0.002), params, rise)
    assert finger_bottom_z(raised, env) == pytest.approx(clear_z)
    # leaning 30 deg, each mm backed off raises the fingers cos(30 deg) mm
    t = np.array([PLATE[0], PLATE[1], scenes.TABLE_Z + 0.008])
    lean, _ = prepare(GraspCandidateIn(leaning(30), t, 0.002, 0.04, 1.0), params)
    rise = table_rise_m(lean, env, params)
    lean_raised, _ = prepare(GraspCandidateIn(leaning(30), t, 0.002, 0.04, 1.0), params, rise)
    assert finger_bottom_z(lean_raised, env) == pytest.approx(clear_z)
    assert rise > (clear_z - finger_bottom_z(lean, env))
    side, _ = prepare(GraspCandidateIn(leaning(90), t, 0.002, 0.04, 1.0), params)
    assert table_rise_m(side, env, params) == float("inf")


def test_pad_cover_is_from_the_object_top_to_the_finger_ends(planner):
    env, params = planner.robot.envelope, planner.params
    cloud = np.vstack([scenes.remove_under(scenes.table(), PLATE, 0.03),
                       scenes.box(PLATE, (0.05, 0.04, 0.009))])
    geo, _ = prepare(top_candidate(PLATE, 0.0075, depth=0.002), params, 0.004)
    cover = pad_cover_m(cloud, geo, env, 0.04, params)
    top_z = scenes.TABLE_Z + 0.009
    assert cover == pytest.approx(top_z - finger_bottom_z(geo, env), abs=1e-6)
    higher, _ = prepare(top_candidate(PLATE, 0.0075, depth=0.002), params, 0.006)
    assert cover > pad_cover_m(cloud, higher, env, 0.04, params)
    assert pad_cover_m(scenes.table(), geo, env, 0.04, params) == 0.0       # nothing between the pads
    assert pad_cover_m(np.full((5, 3), np.nan), geo, env, 0.04, params) == 0.0
