"""Is a camera cloud plausible before detection: its byte order, working range and table plane.

Plain functions on numpy arrays (no ROS). Each check returns a Finding (or None when all is
well): `refuse` says whether the cloud must not be run at all. A refused cloud publishes
nothing, so the latched /best_grasp keeps the last good grasp (graspnet_ros.detector_node).

- Byte order (`byte_order_finding`): a PointCloud2 whose `is_bigendian` flag is wrong reads
  as 1e30s, denormals and NaNs. Both byte orders are read from a sample of the points
  (ros_common.cloud.xyz_in_both_byte_orders); when the other order is plausible and the
  claimed one is not, the flag is wrong: refused.
- Working range (`range_check`): the distance of each point from the optical centre. Too
  many points outside [min_range_m, max_range_m] (a share of the finite points): refused, a
  wrong unit (mm read as m) or a broken driver; otherwise the few outside are dropped.
  Points at exactly (0, 0, 0) in the camera frame are "no return" (some drivers' way of
  saying NaN): dropped and counted, never a reason to refuse.
- Table plane (`support_plane_finding`): the crop box holds the support plane
  (DetectorParams.validate: crop_z_min <= support_z), so a table scene puts points near
  z = support_z. None there: warned, not refused (a view filled by an object or a bin has no
  table in it, and the network's grasps stay valid; the plane only adds object seeds).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ros_common.columns import row_norms, zero_rows

PLAUSIBLE_ABS_M = 100.0   # a coordinate beyond this (m) is no camera's
TINY_M = 1e-6             # non-zero coordinates below this (m) are byte-order debris (denormals)
BYTE_ORDER_RATIO = 3.0    # the other order must be this many times more plausible
BYTE_ORDER_MIN_SHARE = 0.05   # ... and plausible for at least this share of the values
SUPPORT_MIN_SHARE = 0.01  # fewer cropped points near the plane than this share: warned


@dataclass(frozen=True)
class Finding:
    """One check's verdict on a cloud."""

    key: str        # a short key for per-reason log throttling
    text: str       # the reason in words (the caller adds the cloud's stamp)
    refuse: bool    # True: the cloud is not run


def plausible_share(values: np.ndarray) -> float:
    """Share of the values that can be coordinates in metres: finite, |v| < 100, and
    either exactly 0 or at least 1e-6 (a wrong byte order gives denormals)."""
    v = np.abs(np.asarray(values, dtype=np.float64)).ravel()
    if v.size == 0:
        return 0.0
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(v) & (v < PLAUSIBLE_ABS_M) & ((v == 0.0) | (v >= TINY_M))
    return float(ok.mean())


def byte_order_finding(as_flagged: np.ndarray, as_swapped: np.ndarray,
                       claims_big_endian: bool) -> Finding | None:
    """Refusal when the coordinates read in the byte order the cloud does not claim are
    plausible and those in the claimed order are not (see plausible_share)."""
    flagged, swapped = plausible_share(as_flagged), plausible_share(as_swapped)
    if swapped < BYTE_ORDER_MIN_SHARE or swapped < BYTE_ORDER_RATIO * flagged:
        return None
    claim, other = ("big", "little") if claims_big_endian else ("little", "big")
    return Finding("byte_order", f"it claims {claim}-endian but its coordinates read as "
                   f"{other}-endian are plausible ({swapped:.0%} of the values within "
                   f"{PLAUSIBLE_ABS_M:g} m, against {flagged:.0%} as {claim}-endian): the "
                   f"is_bigendian flag is wrong", refuse=True)


@dataclass(frozen=True)
class RangeCheck:
    """keep: (N,) mask of the points to run (in range and not at the origin)."""

    keep: np.ndarray
    near: int          # non-zero points nearer than min_range_m
    far: int           # points beyond max_range_m
    zero: int          # points at exactly (0, 0, 0): no return
    finding: Finding | None

    @property
    def out_of_range(self) -> int:
        return self.near + self.far


def range_check(points: np.ndarray, min_range_m: float, max_range_m: float,
                max_share: float, origin: np.ndarray | None = None) -> RangeCheck:
    """The distances of finite (N,3) points from the optical centre `origin` (the camera's
    position in the points' frame; None: the points are in the camera frame). A point at
    exactly (0, 0, 0) in its own frame is a driver's "no return": dropped, not counted.

    Refused (finding.refuse) when more than max_share of the points (those at the origin
    aside) are nearer than min_range_m or beyond max_range_m."""
    pts = np.asarray(points, dtype=np.float64)
    zero = zero_rows(pts)
    rel = pts if origin is None else pts - np.asarray(origin, dtype=np.float64)
    r = row_norms(rel)
    near, far = (r < min_range_m) & ~zero, r > max_range_m
    n_near, n_far, n_zero = int(near.sum()), int(far.sum()), int(zero.sum())
    counted = len(pts) - n_zero
    finding = None
    if counted and (n_near + n_far) > max_share * counted:
        parts = []
        if n_far:
            parts.append(f"{n_far / counted:.0%} of its points lie beyond {max_range_m} m from "
                         f"the camera (max {r[far].max():.1f} m)")
        if n_near:
            parts.append(f"{n_near / counted:.0%} lie nearer than {min_range_m} m to it "
                         f"(min {r[near].min():.3f} m)")
        finding = Finding("range", " and ".join(parts) + f"; {n_near + n_far} of {counted} "
                          f"points, at most {max_share:.0%} may be: a wrong unit or a broken "
                          f"driver?", refuse=True)
    return RangeCheck(~(near | far | zero), n_near, n_far, n_zero, finding)


def support_plane_finding(z_world: np.ndarray, support_z: float, tolerance_m: float
                          ) -> Finding | None:
    """A warning (not a refusal) when fewer than 1 % of the cropped points (their world z)
    lie within tolerance_m of the support plane z = support_z; tolerance_m 0: no check."""
    z = np.asarray(z_world, dtype=np.float64)
    if tolerance_m <= 0 or len(z) == 0:
        return None
    near = int((np.abs(z - support_z) <= tolerance_m).sum())
    if near >= SUPPORT_MIN_SHARE * len(z):
        return None
    some = "no points" if near == 0 else f"only {near} of {len(z)} points"
    return Finding("support_plane", f"{some} within {tolerance_m * 1e3:.0f} mm of the table "
                   f"plane z={support_z:.2f} in the crop (world z of the cropped points "
                   f"{z.min():.3f} .. {z.max():.3f}): is world_frame/support_z right?",
                   refuse=False)
