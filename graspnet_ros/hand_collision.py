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
pose on the complete geometry), at ~20-70 ms per frame against the baseline's ~3-10 ms.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from graspnet_ros import grasp_rows as gr
from graspnet_ros.gripper import PANDA_GRIPPER, GripperModel
from ros_common.voxels import voxel_centroids

DEFAULT_VOXEL_SIZE = 0.005  # m: finer than the fingers' 14 mm pads
_GRASP_CHUNK = 128  # grasps per KD-tree query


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
        self.points = voxel_centroids(pts, voxel_size) if voxel_size > 0 and len(pts) else pts
        self._tree = cKDTree(self.points) if len(self.points) else None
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
        counts = np.zeros(len(rows), np.int64)
        if self._tree is None or len(rows) == 0:
            return counts
        R = gr.rotations(rows)                       # columns: approach, closing, thickness
        T, depth = gr.translations(rows), rows[:, gr.DEPTH]
        centres = T + np.einsum("mij,mj->mi", R, self._centre0[None, :] + depth[:, None] * [1, 0, 0])
        axes = R.transpose(0, 2, 1)                  # rows: approach, closing, thickness
        z_max = np.abs(np.concatenate([self._lo[:, 2], self._hi[:, 2]])).max()
        for s in range(0, len(rows), _GRASP_CHUNK):
            g_sel = np.arange(s, min(s + _GRASP_CHUNK, len(rows)))
            pairs = cKDTree(centres[g_sel]).sparse_distance_matrix(self._tree, self._radius,
                                                                   output_type="ndarray")
            if len(pairs) == 0:
                continue
            g, j = g_sel[pairs["i"]], pairs["j"]
            rel = self.points[j] - T[g]
            # every box is a thin slab along the thickness axis: test that coordinate first
            z = np.einsum("pk,pk->p", rel, axes[g, 2])
            keep = np.abs(z) < z_max
            g, rel, z = g[keep], rel[keep], z[keep]
            x = np.einsum("pk,pk->p", rel, axes[g, 0]) - depth[g]
            y = np.einsum("pk,pk->p", rel, axes[g, 1])
            inside = np.zeros(len(g), bool)
            for lo, hi in zip(self._lo, self._hi):
                inside |= ((x > lo[0]) & (x < hi[0]) & (y > lo[1]) & (y < hi[1])
                           & (z > lo[2]) & (z < hi[2]))
            counts += np.bincount(g[inside], minlength=len(rows))
        return counts

    def collides(self, rows: np.ndarray, max_points: int = 0) -> np.ndarray:
        """(M,) bool: more than `max_points` cloud points inside the open hand."""
        return self.hits(rows) > max_points
