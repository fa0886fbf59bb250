"""Collision filter of grasps against the observed cloud with the real hand, fully open.

graspnet-baseline's model-free filter (collision.py) places two thin fingers at the
network's predicted width and a narrow corridor behind them. Our executor approaches with
the Panda hand fully open (0.08 m) and its housing is 0.208 m wide, so that filter passes
grasps whose open fingers or housing would hit a neighbour or the table, and rejects some
whose predicted width is too narrow. This one tests the boxes of gripper.GripperModel
(fingers open, housing plus approach corridor; the labels' own model) against the voxelised
cloud: a grasp collides when more than `max_points` cloud points fall inside them.
On the 48 validation views with the shipped weights it raised detector precision@10 from
0.35 to 0.62 and @1 from 0.375 to 0.75 (`eval_model.py --detector`, judged at each grasp's
pose on the complete geometry).

The count is one compiled loop over grasps and points (numba): a bounding-sphere test,
then the hand frame's three coordinates and the boxes. No library counts points in
oriented boxes per pose, and a KD-tree pair list filtered with numpy masks spends most of
its time building and copying pairs: 20 ms for 64 grasps on the 19 872 voxels of the
sim's view, where the loop takes 3 ms (docs/results.md).
"""

from __future__ import annotations

import numba
import numpy as np

from graspnet_ros import grasp_rows as gr
from graspnet_ros.gripper import PANDA_GRIPPER, GripperModel
from ros_common.voxels import voxel_centroids

DEFAULT_VOXEL_SIZE = 0.005  # m: finer than the fingers' 14 mm pads


@numba.njit(cache=True, nogil=True)
def _count_in_boxes(pts: np.ndarray, T: np.ndarray, axes: np.ndarray, depth: np.ndarray,
                    centres: np.ndarray, radius: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(M,) points inside any box (lo, hi) (K, 3) of each grasp frame, bounds excluded.

    pts (N, 3) [m]; grasp g's frame: origin T[g], rows axes[g] (approach, closing,
    thickness), the boxes shifted by depth[g] along the approach; centres[g] and radius
    bound all its boxes."""
    M, N, K = T.shape[0], pts.shape[0], lo.shape[0]
    r2 = radius * radius
    counts = np.zeros(M, np.int64)
    for g in range(M):
        a = axes[g]
        n = 0
        for i in range(N):
            ex = pts[i, 0] - centres[g, 0]
            ey = pts[i, 1] - centres[g, 1]
            ez = pts[i, 2] - centres[g, 2]
            if ex * ex + ey * ey + ez * ez > r2:
                continue
            r0, r1, r2_ = pts[i, 0] - T[g, 0], pts[i, 1] - T[g, 1], pts[i, 2] - T[g, 2]
            x = r0 * a[0, 0] + r1 * a[0, 1] + r2_ * a[0, 2] - depth[g]
            y = r0 * a[1, 0] + r1 * a[1, 1] + r2_ * a[1, 2]
            z = r0 * a[2, 0] + r1 * a[2, 1] + r2_ * a[2, 2]
            for k in range(K):
                if (lo[k, 0] < x < hi[k, 0]) and (lo[k, 1] < y < hi[k, 1]) and (lo[k, 2] < z < hi[k, 2]):
                    n += 1
                    break
        counts[g] = n
    return counts


class HandCollisionFilter:
    """Counts the cloud points inside the open hand's solid boxes for grasp rows.

    Args:
        scene_points: (N, 3) cloud in the grasps' frame [m] (e.g. the cropped camera cloud).
        gripper: hand geometry; the Panda hand by default.
        voxel_size: voxel edge [m] of the down-sampling; 0 keeps the points as given.
        margin: each box grows by this much on every side [m].
    """

    def __init__(self, scene_points: np.ndarray, gripper: GripperModel = PANDA_GRIPPER,
                 voxel_size: float = DEFAULT_VOXEL_SIZE, margin: float = 0.0):
        pts = np.asarray(scene_points, dtype=np.float64).reshape(-1, 3)
        self.points = np.ascontiguousarray(voxel_centroids(pts, voxel_size) if voxel_size > 0 and len(pts) else pts)
        # solid boxes at depth 0 (the fingertips at the grasp point); a grasp's depth d only
        # shifts them along the approach axis x
        solid = [b for name, b in gripper.boxes(0.0).items() if name != "closing"]
        self._lo = np.stack([lo for lo, _ in solid]) - margin          # (K, 3)
        self._hi = np.stack([hi for _, hi in solid]) + margin
        lo, hi = self._lo.min(axis=0), self._hi.max(axis=0)
        self._centre0 = 0.5 * (lo + hi)                                # union box, depth 0
        self._radius = float(np.linalg.norm(0.5 * (hi - lo))) + 1e-6

    def hits(self, rows: np.ndarray) -> np.ndarray:
        """(M,) number of cloud points inside the open hand of each grasp row (M, 17)."""
        rows = gr.as_rows(rows)
        if len(self.points) == 0 or len(rows) == 0:
            return np.zeros(len(rows), np.int64)
        R = gr.rotations(rows)                       # columns: approach, closing, thickness
        T, depth = gr.translations(rows), rows[:, gr.DEPTH]
        centres = T + np.einsum("mij,mj->mi", R, self._centre0[None, :] + depth[:, None] * [1, 0, 0])
        axes = np.ascontiguousarray(R.transpose(0, 2, 1))   # rows: approach, closing, thickness
        return _count_in_boxes(self.points, np.ascontiguousarray(T), axes,
                               np.ascontiguousarray(depth, dtype=np.float64), centres,
                               self._radius, self._lo, self._hi)

    def collides(self, rows: np.ndarray, max_points: int = 0) -> np.ndarray:
        """(M,) bool: more than `max_points` cloud points inside the open hand."""
        return self.hits(rows) > max_points
