"""The depth ladder's last rung on flat objects: the hand held back along its approach until
the fingers clear the table, kept only while the pads still reach down the object's side.

Why: the Panda's fingers reach ~7 mm past the fingertip point that a grasp's depth places, so
on a plate under ~10 mm tall even the shallowest rung (min_depth_m) ends with the fingers
within hand_table_clearance_m of the table, and every candidate is refused. Raised by the
few mm the table asks for, the pads still cover most of the plate's height."""

import numpy as np

from grasp_run.collision_world import HandEnvelope
from grasp_run.grasp_pose import GraspGeometry
from grasp_run.params import ExecutorParams
from grasp_run.width_scan import PAD_HALF_WIDTH_M

# The fingers' lowest box corner ends this far above the plane the hand keeps clear of
# (table + hand_table_clearance_m): the rise is computed on boxes, the check runs on hulls,
# and a rise that only just clears would leave the approach's last waypoint at the limit.
TABLE_RISE_MARGIN_M = 0.0005
# Points this far beyond half the measured width, across the closing axis, still count as
# between the pads (the width is the span of the points themselves).
PAD_GAP_TOL_M = 0.002


def finger_bottom_z(geo: GraspGeometry, env: HandEnvelope) -> float:
    """The lowest world z [m] of the open fingers' boxes at the grasp pose, either hand flip."""
    return float(min((env.finger_corners @ R.T + geo.grasp_pos)[:, 2].min()
                     for R in geo.hand_rotations()))


def table_rise_m(geo: GraspGeometry, env: HandEnvelope, params: ExecutorParams) -> float:
    """How far [m] the hand must back off along its approach for the fingers to end
    TABLE_RISE_MARGIN_M above table_z_m + hand_table_clearance_m: 0 when they already do,
    inf when the approach does not point down (backing off would not raise them)."""
    need = (params.table_z_m + params.hand_table_clearance_m + TABLE_RISE_MARGIN_M
            - finger_bottom_z(geo, env))
    if need <= 0:
        return 0.0
    down = -float(geo.approach[2])
    return need / down if down > 1e-3 else float("inf")


def pad_cover_m(cloud_world: np.ndarray, geo: GraspGeometry, env: HandEnvelope, width_m: float,
                params: ExecutorParams) -> float:
    """How far [m] the fingers reach along the approach past the object's top, the nearest
    cloud point between the pads (table points dropped); 0 when none lies there.

    The object rests on the table the fingers were raised from, so this is the height of it
    the pads can squeeze."""
    pts = np.asarray(cloud_world, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    pts = pts[pts[:, 2] > params.table_z_m + params.table_clearance_m]
    rel = (pts - geo.contact) @ geo.grasp_R        # x approach, y closing, z thickness
    palm_x, tip_x = env.approach_span(geo)
    between = ((np.abs(rel[:, 1]) <= width_m / 2 + PAD_GAP_TOL_M)
               & (np.abs(rel[:, 2]) <= PAD_HALF_WIDTH_M)
               & (rel[:, 0] >= palm_x) & (rel[:, 0] <= tip_x))
    if not np.any(between):
        return 0.0
    return float(tip_x - rel[between, 0].min())
