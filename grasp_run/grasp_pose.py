"""Candidate to hand poses: contact, approach, hand orientation, grasp/hover/lift."""

from dataclasses import dataclass

import numpy as np

from grasp_run.params import ExecutorParams
from panda_description import HAND_TO_FINGERTIP_M

# A flipped hand (180° about the approach) holds the same grasp: the fingers are symmetric.
FLIP_ABOUT_APPROACH = np.diag([-1.0, -1.0, 1.0])


@dataclass(frozen=True)
class GraspCandidateIn:
    """One candidate as the executor receives it (world frame)."""

    R: np.ndarray          # 3x3: col 0 approach, col 1 closing, col 2 thickness
    t: np.ndarray          # contact point [m]
    depth_m: float
    width_net_m: float     # the network's width, logged only
    score: float


@dataclass(frozen=True)
class GraspGeometry:
    """Everything prepare() derives from one candidate; all poses are of the hand frame."""

    grasp_R: np.ndarray
    contact: np.ndarray
    approach: np.ndarray
    closing: np.ndarray
    depth_m: float
    hand_R: np.ndarray
    grasp_pos: np.ndarray
    hover_pos: np.ndarray
    lift_pos: np.ndarray
    rise_m: float = 0.0    # the hand held this far back along the approach (table_rise.py)

    def hand_rotations(self) -> list[np.ndarray]:
        """The hand orientation and its 180°-flipped twin (same closing line)."""
        return [self.hand_R, self.hand_R @ FLIP_ABOUT_APPROACH]

    @staticmethod
    def pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        return T


def hand_rotation(grasp_R: np.ndarray) -> np.ndarray:
    """Panda hand axes from grasp axes: hand z = approach, hand y = closing (right-handed)."""
    return np.column_stack([-grasp_R[:, 2], grasp_R[:, 1], grasp_R[:, 0]])


def orthonormal_or_reason(R: np.ndarray) -> str | None:
    """None when R is a proper rotation; else why the orientation is unusable."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        return "orientation has non-finite entries"
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-3:
        return "orientation is not orthonormal"
    if np.linalg.det(R) < 0:
        return "orientation is left-handed"
    return None


def grasp_depth(depth_m: float, params: ExecutorParams) -> float:
    """The candidate's depth, or the default when it carries none (a single top-level pose)."""
    return float(depth_m) if np.isfinite(depth_m) and depth_m > 0 else params.default_depth_m


def prepare(c: GraspCandidateIn, params: ExecutorParams,
            rise_m: float = 0.0) -> tuple[GraspGeometry | None, str]:
    """Hand poses for candidate c, or (None, reason) when its orientation is unusable.
    rise_m [m] holds the hand that much further back along the approach than the depth says
    (the fingers clear the table over a flat object, table_rise.py)."""
    why = orthonormal_or_reason(c.R)
    if why is None and not np.all(np.isfinite(c.t)):
        why = "contact point is not finite"
    if why is not None:
        return None, why
    R = np.asarray(c.R, dtype=float)
    a = R[:, 0]
    contact = np.asarray(c.t, dtype=float)
    depth = grasp_depth(c.depth_m, params)
    # Fingertips land at contact + a*depth; the hand origin sits finger_offset behind them.
    grasp_pos = contact + a * (depth - params.descend_gap_m - rise_m - HAND_TO_FINGERTIP_M)
    hover_pos = grasp_pos - a * params.approach_dist_m
    # Lift in world +z: lifting along the approach would drag a side-grasped object.
    lift_pos = grasp_pos + np.array([0.0, 0.0, params.lift_height_m])
    geo = GraspGeometry(R, contact, a, R[:, 1], depth, hand_rotation(R),
                        grasp_pos, hover_pos, lift_pos, float(rise_m))
    return geo, "ok"
