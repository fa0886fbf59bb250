"""Execution width from the snapshot cloud: the radius-plateau scan (design notes in docs/)."""

from dataclasses import dataclass, field, replace

import numpy as np

from grasp_run.params import ExecutorParams
from grasp_run.segmentation import grid_labels
from panda_description import FINGER_MAX_M

# The slab's back end is graspnet's gripper model (plot_gripper_pro_max): the finger base
# sits DEPTH_BASE + FINGER_WIDTH behind the grasp point; the front end is the fingertip.
DEPTH_BASE_M = 0.02
FINGER_WIDTH_M = 0.004
MIN_SLAB_FRONT_M = 0.005
# Half the finger pads' breadth across the closing plane (graspnet's gripper height 20 mm):
# only what lies in that band is squeezed.
PAD_HALF_WIDTH_M = 0.01
# The close command never goes below 0.008 m per finger: narrower is refused.
MIN_WIDTH_M = 2 * 0.008
MAX_WIDTH_M = 2 * FINGER_MAX_M
# Segmentation grid of the grasped piece: gaps under one cell are bridged (the camera's
# points lie up to ~3 mm apart on faces seen obliquely), wider ones separate two objects.
PIECE_CELL_M = 0.004


@dataclass(frozen=True)
class WidthRow:
    """One radius of the scan: how many slab points the ball holds and their spread."""

    r_m: float
    n_points: int
    span_m: float | None  # None when too few points to count


@dataclass(frozen=True)
class WidthResult:
    """The measured width (or why there is none) and the whole r-table for the log."""

    width_m: float | None
    reason: str
    rows: list[WidthRow] = field(default_factory=list)
    plateau_start_r_m: float | None = None
    plateau_end_r_m: float | None = None
    piece_only: bool = False  # scanned on the grasped piece: the whole cloud's scan refused
    # The middle of the measured span along the closing axis, from the contact [m]: where
    # the hand must be centred for both fingers to meet the object together.
    centre_m: float | None = None

    @property
    def ok(self) -> bool:
        return self.width_m is not None

    def table(self) -> str:
        lines = []
        for row in self.rows:
            span = "too few points" if row.span_m is None else f"span {row.span_m * 1e3:6.1f} mm"
            mark = ""
            if self.plateau_start_r_m is not None and np.isclose(row.r_m, self.plateau_start_r_m):
                mark = "  <- plateau start (taken)"
            elif self.plateau_end_r_m is not None and np.isclose(row.r_m, self.plateau_end_r_m):
                mark = "  <- plateau end"
            lines.append(f"r={row.r_m * 1e3:5.1f} mm  n={row.n_points:5d}  {span}{mark}")
        return "\n".join(lines)


def scan_radii(params: ExecutorParams) -> np.ndarray:
    """r_min, r_min + step, ... up to r_max inclusive (rounded so 0.080 is not lost)."""
    steps = int(round((params.width_scan_r_max - params.width_scan_r_min) / params.width_scan_r_step))
    return params.width_scan_r_min + params.width_scan_r_step * np.arange(steps + 1)


def _scan_rows(r2: np.ndarray, dc: np.ndarray, params: ExecutorParams) -> list[WidthRow]:
    rows = []
    for r in scan_radii(params):
        inside = r2 <= r * r
        n = int(np.count_nonzero(inside))
        span = float(dc[inside].max() - dc[inside].min()) if n >= params.width_min_points else None
        rows.append(WidthRow(float(r), n, span))
    return rows


def find_plateau(spans: list[float], tol: float) -> tuple[int, int] | None:
    """Index of the plateau's start and end in `spans`, or None without a plateau.

    Start = the first r_{k+1} with two successive steps growing at most tol (looking two
    steps ahead so one sparse row cannot fake a plateau). End = the last row still within
    tol of the start: only logged, since the end is where the table creeps in.
    """
    for k in range(len(spans) - 2):
        if spans[k + 1] <= spans[k] * (1 + tol) and spans[k + 2] <= spans[k + 1] * (1 + tol):
            start = k + 1
            end = start
            while end + 1 < len(spans) and spans[end + 1] <= spans[start] * (1 + tol):
                end += 1
            return start, end
    return None


def measure_width(
    cloud_world: np.ndarray,
    grasp_R: np.ndarray,
    grasp_t: np.ndarray,
    depth_m: float,
    params: ExecutorParams,
) -> WidthResult:
    """Width of the object along the closing axis (grasp_R[:, 1]) around contact grasp_t.

    The scan runs on the whole cloud first. In clutter the ball also gathers the grasped
    object's neighbours, so the spread keeps growing or reads too wide; when that refuses the
    grasp, the scan runs again on the grasped piece alone (`grasped_piece`) and its answer
    counts if it finds a width. Neighbours in the fingers' way are the collision check's job.
    """
    t = np.asarray(grasp_t, dtype=float)
    rel = np.asarray(cloud_world, dtype=float).reshape(-1, 3) - t
    r2 = np.einsum("ij,ij->i", rel, rel)
    near = r2 <= params.width_scan_r_max**2  # also drops NaN rows: comparisons with NaN fail
    if not np.any(near):
        return WidthResult(None, f"no cloud points within {params.width_scan_r_max * 1e3:.0f} mm "
                                 "of the contact point (target out of view?)")
    whole = _scan(rel[near], r2[near], grasp_R, depth_m, params)
    if whole.ok or not whole.rows:
        return whole
    piece = grasped_piece(rel[near] + t, t, params)
    alone = _scan(piece - t, np.einsum("ij,ij->i", piece - t, piece - t), grasp_R, depth_m, params)
    if alone.ok:
        return replace(alone, piece_only=True)
    if whole.plateau_start_r_m is None and alone.plateau_start_r_m is not None:
        # The piece's scan got further (on a flat object the ball soon takes in the table):
        # its refusal is the true one.
        return replace(alone, piece_only=True,
                       reason=alone.reason + " (the grasped piece alone; on the whole cloud the "
                                             "spread kept growing)")
    return whole


def grasped_piece(points: np.ndarray, grasp_t: np.ndarray, params: ExecutorParams) -> np.ndarray:
    """The points connected to the one nearest the contact, table dropped (it joins everything).

    Components on a PIECE_CELL_M grid (segmentation.grid_labels).
    """
    pts = points[points[:, 2] > params.table_z_m + params.table_clearance_m]
    if len(pts) == 0:
        return pts
    labels = grid_labels(pts, PIECE_CELL_M)
    d = pts - grasp_t
    return pts[labels == labels[np.argmin(np.einsum("ij,ij->i", d, d))]]


def _scan(rel: np.ndarray, r2: np.ndarray, grasp_R: np.ndarray, depth_m: float,
          params: ExecutorParams) -> WidthResult:
    """The radius-plateau scan on points relative to the contact (all within r_max)."""
    da = rel @ grasp_R[:, 0]
    slab = (da >= -(DEPTH_BASE_M + FINGER_WIDTH_M)) & (da <= max(depth_m, MIN_SLAB_FRONT_M))
    dc = rel[slab] @ grasp_R[:, 1]
    rows = _scan_rows(r2[slab], dc, params)
    valid = [row for row in rows if row.span_m is not None]
    if len(valid) < 3:
        return WidthResult(None, f"too few valid rows in the width scan ({len(valid)} < 3): "
                                 "the cloud is too sparse around the contact", rows)
    plateau = find_plateau([row.span_m for row in valid], params.width_plateau_tol)
    if plateau is None:
        return WidthResult(None, "no plateau in the width scan (the spread keeps growing): the "
                                 "object is larger than r_max or not one rigid piece", rows)
    start, end = valid[plateau[0]], valid[plateau[1]]
    width = start.span_m
    spanned = dc[r2[slab] <= start.r_m ** 2]
    result = dict(rows=rows, plateau_start_r_m=start.r_m, plateau_end_r_m=end.r_m,
                  centre_m=float(0.5 * (spanned.max() + spanned.min())))
    if width > MAX_WIDTH_M:
        return WidthResult(None, f"measured width {width * 1e3:.1f} mm exceeds the "
                                 f"{MAX_WIDTH_M * 1e3:.0f} mm opening", **result)
    if width < MIN_WIDTH_M:
        return WidthResult(None, f"measured width {width * 1e3:.1f} mm is narrower than the "
                                 f"{MIN_WIDTH_M * 1e3:.0f} mm the gripper can close to", **result)
    under_pads = span_between_pads(rel[slab], grasp_R)
    if under_pads < width - params.width_pads_tol_m:
        return WidthResult(None, f"only {under_pads * 1e3:.1f} mm of the {width * 1e3:.1f} mm "
                                 "measured lies between the finger pads: they would close past "
                                 "it (the grasp is off the object's middle)", **result)
    return WidthResult(width, "ok", **result)


def span_between_pads(slab_rel: np.ndarray, grasp_R: np.ndarray) -> float:
    """Spread along the closing axis of the slab points in the pads' band (0 if none).

    The ball of the radius scan reaches beyond the pads' 20 mm: on a round object grasped
    near its rim the ball sees the whole diameter while the pads only meet a short chord.
    """
    dc, db = slab_rel @ grasp_R[:, 1], slab_rel @ grasp_R[:, 2]
    band = (np.abs(db) <= PAD_HALF_WIDTH_M) & (np.abs(dc) <= FINGER_MAX_M)
    return float(np.ptp(dc[band])) if np.count_nonzero(band) >= 2 else 0.0

