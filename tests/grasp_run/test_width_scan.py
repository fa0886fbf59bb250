"""Width scan on synthetic clouds of the pick-and-place scene's three objects."""

import numpy as np
import pytest

from grasp_harness import scenes
from grasp_run.params import ExecutorParams
from grasp_run.width_scan import find_plateau, measure_width

P = ExecutorParams()


@pytest.fixture(scope="module")
def cloud():
    return scenes.seed_scene()


@pytest.mark.parametrize("name,center,height,truth", [
    ("cube40", scenes.CUBE40["center"], 0.04, 0.04),
    ("cyl60", scenes.CYL60["center"], 0.06, 0.06),
    ("cube50", scenes.CUBE50["center"], 0.05, 0.05),
])
@pytest.mark.parametrize("closing", [(0, 1, 0), (1, 0, 0)])
def test_seed_objects_within_1mm(cloud, name, center, height, truth, closing):
    t = np.array([center[0], center[1], scenes.TABLE_Z + height])
    res = measure_width(cloud, scenes.top_grasp_R(closing), t, 0.02, P)
    assert res.ok, res.reason + "\n" + res.table()
    assert abs(res.width_m - truth) <= 0.001, res.table()
    assert len(res.rows) == 14  # 15..80 mm in 5 mm steps, the whole table is kept



@pytest.mark.parametrize("offset_m", [-0.012, 0.0, 0.008])
def test_the_widths_middle_is_given_from_the_contact(cloud, offset_m):
    """A contact moved along the closing axis off the 50 mm cube's middle: the same width,
    and centre_m says how far back the middle lies."""
    cx, cy = scenes.CUBE50["center"]
    t = np.array([cx, cy + offset_m, scenes.TABLE_Z + 0.05])
    res = measure_width(cloud, scenes.top_grasp_R((0, 1, 0)), t, 0.02, P)
    assert res.ok, res.reason + "\n" + res.table()
    assert res.width_m == pytest.approx(0.05, abs=0.001)
    assert res.centre_m == pytest.approx(-offset_m, abs=0.001)

def test_rotated_cube_measures_along_closing_axis_only(cloud):
    """A 30 x 60 mm box: narrow along world y only. Closing along y reads 30, along x 60."""
    slab = scenes.box((0.45, 0.0), (0.06, 0.03, 0.04))
    pts = np.vstack([scenes.table(), slab])
    t = np.array([0.45, 0.0, 0.24])
    narrow = measure_width(pts, scenes.top_grasp_R((0, 1, 0)), t, 0.02, P)
    wide = measure_width(pts, scenes.top_grasp_R((1, 0, 0)), t, 0.02, P)
    assert abs(narrow.width_m - 0.03) <= 0.001, narrow.table()
    assert abs(wide.width_m - 0.06) <= 0.001, wide.table()


def test_plateau_start_not_end_is_taken():
    """A 50 mm cube as a real scan logged it: 50.0 at r=30, creeping to 51.7 at r=60, 60.1 at r=65."""
    cube = scenes.box((0.5, 0.0), (0.05, 0.05, 0.05))
    t = np.array([0.5, 0.0, 0.25])
    R = scenes.top_grasp_R((0, 1, 0))

    def contaminant(r, dc):  # a point at distance r from t, dc along closing, in the slab
        dz = 0.01
        dx = np.sqrt(r**2 - dc**2 - dz**2)
        return t + np.array([dx, dc, -dz])

    extra = np.array([contaminant(0.044, 0.0261), contaminant(0.059, 0.0267),
                      contaminant(0.064, 0.0351)])
    res = measure_width(np.vstack([cube, extra]), R, t, 0.02, P)
    assert res.ok, res.table()
    assert res.plateau_end_r_m - res.plateau_start_r_m >= P.width_scan_r_step - 1e-9
    spans = {round(row.r_m * 1e3): row.span_m for row in res.rows}
    assert abs(res.width_m - 0.05) <= 0.001
    assert res.width_m == spans[round(res.plateau_start_r_m * 1e3)]
    assert res.width_m < spans[round(res.plateau_end_r_m * 1e3)]


def test_find_plateau_looks_two_steps_ahead():
    # one sparse row (35 -> 35) must not fake a plateau when the next step grows again
    assert find_plateau([20, 35, 35, 45, 50, 50.5, 51, 70], 0.05) == (5, 6)  # r_{k+1}, k = 4
    assert find_plateau([10, 20, 30, 40], 0.05) is None


def test_failure_reasons(cloud):
    R = scenes.top_grasp_R()
    far = measure_width(cloud, R, np.array([2.0, 2.0, 2.0]), 0.02, P)
    assert not far.ok and "no cloud points" in far.reason
    sparse = measure_width(cloud[:0].reshape(0, 3), R, np.zeros(3), 0.02, P)
    assert not sparse.ok
    few = measure_width(np.array([[0.5, 0.0, 0.25], [0.5, 0.01, 0.25]]), R,
                        np.array([0.5, 0.0, 0.25]), 0.02, P)
    assert not few.ok and "too few valid rows" in few.reason
    big = scenes.box((0.5, 0.0), (0.12, 0.12, 0.04), step=0.003)
    wide = measure_width(big, R, np.array([0.5, 0.0, 0.24]), 0.02, P)
    assert not wide.ok and ("no plateau" in wide.reason or "exceeds" in wide.reason)
    thin = scenes.box((0.5, 0.0), (0.05, 0.01, 0.04))
    narrow = measure_width(np.vstack([thin, scenes.table()]), R, np.array([0.5, 0.0, 0.24]),
                           0.02, P)
    assert not narrow.ok and "narrower" in narrow.reason, narrow.table()


def test_wider_than_opening_rejected():
    box = scenes.box((0.5, 0.0), (0.05, 0.09, 0.04))
    res = measure_width(box, scenes.top_grasp_R((0, 1, 0)), np.array([0.5, 0.0, 0.24]), 0.02, P)
    assert not res.ok and "exceeds" in res.reason, res.table()


def test_nan_points_are_ignored(cloud):
    noisy = np.vstack([cloud, np.full((100, 3), np.nan)])
    t = np.array([*scenes.CUBE40["center"], 0.24])
    assert abs(measure_width(noisy, scenes.top_grasp_R(), t, 0.02, P).width_m - 0.04) <= 0.001



def test_grasp_near_a_cylinders_rim_is_refused(cloud):
    """Grasp point 29 mm off the axis, closing along the rim's tangent: the ball still sees
    the whole 60 mm diameter, the pads' band (19..39 mm off the axis) at most a 46 mm chord."""
    cx, cy = scenes.CYL60["center"]
    top = scenes.TABLE_Z + scenes.CYL60["height"]
    centred = measure_width(cloud, scenes.top_grasp_R((0, 1, 0)), np.array([cx, cy, top]), 0.02, P)
    rim = measure_width(cloud, scenes.top_grasp_R((0, 1, 0)), np.array([cx + 0.029, cy, top]), 0.02, P)
    assert centred.ok, centred.reason
    assert not rim.ok and "between the finger pads" in rim.reason, rim.reason + "\n" + rim.table()


def test_neighbour_across_a_gap_is_left_out():
    """A 40 mm box with a 60 mm box 10 mm beside it along the closing axis: the whole cloud's
    ball takes in both before its spread settles, the grasped piece alone reads 40 mm."""
    grasped = scenes.box((0.5, 0.0), (0.04, 0.04, 0.04))
    beside = scenes.box((0.5, 0.06), (0.04, 0.06, 0.04))
    t = np.array([0.5, 0.0, 0.24])
    res = measure_width(np.vstack([scenes.table(), grasped, beside]), scenes.top_grasp_R((0, 1, 0)),
                        t, 0.02, P)
    assert res.ok and res.piece_only, res.reason + "\n" + res.table()
    assert abs(res.width_m - 0.04) <= 0.001, res.table()
    alone = measure_width(np.vstack([scenes.table(), grasped]), scenes.top_grasp_R((0, 1, 0)),
                          t, 0.02, P)
    assert alone.ok and not alone.piece_only  # the whole cloud's scan answers first


def test_touching_neighbour_still_refused():
    """No gap: the two boxes are one piece to the cloud, and 100 mm is wider than the opening."""
    grasped = scenes.box((0.5, 0.0), (0.04, 0.04, 0.04))
    touching = scenes.box((0.5, 0.05), (0.04, 0.06, 0.04))
    res = measure_width(np.vstack([scenes.table(), grasped, touching]),
                        scenes.top_grasp_R((0, 1, 0)), np.array([0.5, 0.0, 0.24]), 0.02, P)
    assert not res.ok and not res.piece_only, res.table()


def test_a_plate_refused_on_its_own_scan_says_why():
    """A 10 mm plate turned 0.5 rad, closed across along y: the whole cloud's ball soon takes
    in the table (no plateau), the plate's own scan finds 57 mm but the pads' band meets only
    45 mm of it. The refusal given is the plate's, the one that names the real problem."""
    plate = scenes.box((0.5, 0.0), (0.065, 0.03, 0.01), rot_z=0.5)
    cloud = np.vstack([scenes.table(step=0.004), plate])
    res = measure_width(cloud, scenes.top_grasp_R((0, 1, 0)), np.array([0.5, 0.0, scenes.TABLE_Z + 0.01]),
                        0.02, P)
    assert not res.ok and res.piece_only, res.reason
    assert "between the finger pads" in res.reason and "grasped piece alone" in res.reason, res.reason
    assert res.plateau_start_r_m is not None, res.table()
