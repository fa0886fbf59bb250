"""Model-free collision filter of graspnet-baseline, memory-bounded (no M x N x 3 array).

For every grasp the scene points (voxelised) are moved into the grasp frame (x = approach,
y = closing, z = finger thickness) and counted inside four boxes: left finger, right
finger, finger base and the approach corridor in front of the base. The count divided by
the regions' volume in voxel units is an "IoU"; above the threshold the grasp collides.
The regions, their strict/non-strict bounds, the float32 evaluation of the thresholds and
the denominators are those of ``utils/collision_detector.py`` (seed section 2-5-2).

The official code builds ``scene_points - T`` for all grasps at once, an (M, N, 3) float64
array (graspnetAPI issue 42: terabytes for big clouds). Here a KD-tree over the scene
returns, per chunk of grasps, only the points inside each grasp's bounding sphere of the
four boxes; the exact masks then run on those few pairs. Memory is O(pairs in a chunk).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .grasps import GraspArray

try:  # imported once here: the first import costs about a second
    import open3d as _o3d
except ImportError:  # pragma: no cover - the numpy fallback below is used instead
    _o3d = None

FINGER_WIDTH = 0.01  # m, hard-coded in the official detector
FINGER_LENGTH = 0.06  # m
DEFAULT_VOXEL_SIZE = 0.01  # m
DEFAULT_APPROACH_DIST = 0.05  # m
DEFAULT_COLLISION_THRESH = 0.01

_GRASP_CHUNK = 256
_CELLS = 3  # prefilter cells per axis (x, y) of a grasp's box


def voxel_down_sample(points: np.ndarray, voxel_size: float) -> np.ndarray:
    """Voxel-grid centroids (float64), via open3d as the official detector does."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] == 0:
        return pts
    if _o3d is None:  # same grid rule as open3d: voxel index from (p - (min - v/2)) / v
        origin = pts.min(axis=0) - voxel_size * 0.5
        key = np.floor((pts - origin) / voxel_size).astype(np.int64)
        _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        sums = np.zeros((counts.shape[0], 3))
        np.add.at(sums, inv.reshape(-1), pts)
        return sums / counts[:, None]
    pc = _o3d.geometry.PointCloud()
    pc.points = _o3d.utility.Vector3dVector(pts)
    return np.asarray(pc.voxel_down_sample(voxel_size).points)


def _as_rows(grasps: GraspArray | np.ndarray) -> np.ndarray:
    return grasps.to_array() if isinstance(grasps, GraspArray) else np.asarray(grasps, dtype=np.float64)


def _thresholds(rows: np.ndarray, approach_dist: float, fw: float, fl: float, voxel: float):
    """Per-grasp bounds and volumes, in float32 like the official code on float32 grasps."""
    f32 = np.float32
    h = rows[:, 2].astype(f32)
    d = rows[:, 3].astype(f32)
    w = rows[:, 1].astype(f32)
    th = dict(
        h_half=h / f32(2),
        d_lo=d - f32(fl),
        w_half=w / f32(2),
        w_out=w / f32(2) + f32(fw),
        base_lo=d - f32(fl) - f32(fw),
        shift_lo=d - f32(fl) - f32(fw) - f32(approach_dist),
        d=d,
    )
    v3 = f32(voxel**3)
    lr = h * f32(fl) * f32(fw) / v3
    bottom = h * (w + f32(2 * fw)) * f32(fw) / v3
    shifting = h * (w + f32(2 * fw)) * f32(approach_dist) / v3
    th["volume"] = lr * f32(2) + bottom + shifting
    th["lr_volume"], th["bottom_volume"], th["shifting_volume"] = lr, bottom, shifting
    return th


def _region_masks(local: np.ndarray, th: dict, g: np.ndarray):
    """left, right, bottom, shifting masks for pairs; ``g`` indexes the grasp of each pair."""
    x, y, z = local[..., 0], local[..., 1], local[..., 2]
    hh = th["h_half"][g]
    m1 = (z > -hh) & (z < hh)
    m2 = (x > th["d_lo"][g]) & (x < th["d"][g])
    m3 = y > -th["w_out"][g]
    m4 = y < -th["w_half"][g]
    m5 = y < th["w_out"][g]
    m6 = y > th["w_half"][g]
    m7 = (x <= th["d_lo"][g]) & (x > th["base_lo"][g])
    m8 = (x <= th["base_lo"][g]) & (x > th["shift_lo"][g])
    left = m1 & m2 & m3 & m4
    right = m1 & m2 & m5 & m6
    bottom = m1 & m3 & m5 & m7
    shifting = m1 & m3 & m5 & m8
    return left, right, bottom, shifting


class ModelFreeCollisionDetector:
    """Collision check of grasps against a scene cloud without object models.

    Args:
        scene_points: (N, 3) scene cloud in the grasps' frame (metres), e.g. the full
            cropped camera-frame cloud.
        voxel_size: voxel edge (m) for the down-sampling and the volume denominators.
    """

    def __init__(self, scene_points: np.ndarray, voxel_size: float = DEFAULT_VOXEL_SIZE,
                 finger_width: float = FINGER_WIDTH, finger_length: float = FINGER_LENGTH):
        self.finger_width = finger_width
        self.finger_length = finger_length
        self.voxel_size = voxel_size
        self.scene_points = voxel_down_sample(scene_points, voxel_size)
        self._tree = cKDTree(self.scene_points) if self.scene_points.shape[0] else None

    def detect(self, grasps: GraspArray | np.ndarray, approach_dist: float = DEFAULT_APPROACH_DIST,
               collision_thresh: float = DEFAULT_COLLISION_THRESH, return_ious: bool = False):
        """Boolean (M,) mask, True = collision; with ``return_ious`` also
        ``[global, left, right, bottom, shifting]`` IoU arrays (M,)."""
        rows = _as_rows(grasps)
        M = rows.shape[0]
        approach_dist = max(approach_dist, self.finger_width)
        fw, fl = self.finger_width, self.finger_length
        th = _thresholds(rows, approach_dist, fw, fl, self.voxel_size)
        counts = np.zeros((5, M), dtype=np.int64)  # global, left, right, bottom, shifting
        if M and self._tree is not None:
            self._count(rows, th, counts)
        global_iou = counts[0] / (th["volume"] + np.float32(1e-6))
        mask = global_iou > collision_thresh
        if not return_ious:
            return mask
        ious = [global_iou,
                counts[1] / (th["lr_volume"] + np.float32(1e-6)),
                counts[2] / (th["lr_volume"] + np.float32(1e-6)),
                counts[3] / (th["bottom_volume"] + np.float32(1e-6)),
                counts[4] / (th["shifting_volume"] + np.float32(1e-6))]
        return mask, ious

    def _count(self, rows: np.ndarray, th: dict, counts: np.ndarray) -> None:
        """Fill counts (5, M) from the points near each grasp.

        Each grasp's union box (x in (shift_lo, depth), |y| < w/2 + fw, |z| < h/2) is cut
        into _CELLS x _CELLS cells along x and y; a KD-tree returns the scene points in
        each cell's circumscribed sphere, and a pair only counts when the point's local
        coordinates fall in that very cell, so no point is counted twice and every point
        inside the box is seen (a sphere around the whole box would test ~9x its volume).
        """
        M = rows.shape[0]
        n = _CELLS
        R = rows[:, 4:13].reshape(-1, 3, 3)
        T = rows[:, 13:16]
        x_lo = th["shift_lo"].astype(np.float64)
        x_hi = th["d"].astype(np.float64)
        y_half = th["w_out"].astype(np.float64)
        z_half = th["h_half"].astype(np.float64)
        cx = (x_hi - x_lo) / n
        cy = 2.0 * y_half / n
        ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        ix, iy = ix.reshape(-1), iy.reshape(-1)
        loc = np.zeros((M, n * n, 3))
        loc[:, :, 0] = x_lo[:, None] + (ix[None, :] + 0.5) * cx[:, None]
        loc[:, :, 1] = -y_half[:, None] + (iy[None, :] + 0.5) * cy[:, None]
        centres = (T[:, None, :] + np.einsum("mij,mcj->mci", R, loc)).reshape(-1, 3)
        radius = np.sqrt((0.5 * cx) ** 2 + (0.5 * cy) ** 2 + z_half**2) * (1 + 1e-6) + 1e-6
        # per-grasp rows gathered per pair: T, R (row-major), the x/y cell geometry; then the region
        # bounds of its grasp (float32 bounds widen exactly to float64, as in numpy's
        # float64-vs-float32 comparisons of the official code)
        f64 = {k: th[k].astype(np.float64) for k in ("h_half", "d_lo", "d", "w_half", "w_out", "base_lo", "shift_lo")}
        geo = np.concatenate([T, rows[:, 4:13], x_lo[:, None], cx[:, None], -y_half[:, None], cy[:, None]], axis=1)
        bounds = np.stack([f64[k] for k in ("h_half", "d_lo", "d", "w_half", "w_out", "base_lo", "shift_lo")],
                          axis=1)
        # chunks of grasps with similar sphere radius keep each chunk's query radius tight
        by_radius = np.argsort(radius, kind="stable")
        cell = np.arange(n * n)
        for s in range(0, M, _GRASP_CHUNK):
            gsel = by_radius[s : s + _GRASP_CHUNK]
            qidx = (gsel[:, None] * (n * n) + cell[None, :]).reshape(-1)
            sub = cKDTree(centres[qidx]).sparse_distance_matrix(self._tree, float(radius[gsel].max()),
                                                               output_type="ndarray")
            if sub.shape[0] == 0:
                continue
            q = qidx[np.ascontiguousarray(sub["i"])]
            g = q // (n * n)
            pg = geo[g]  # pose and cell geometry only; bounds are gathered after the cull
            tgt = self.scene_points[np.ascontiguousarray(sub["j"])] - pg[:, 0:3]
            local = (tgt[:, 0:1] * pg[:, 3:6] + tgt[:, 1:2] * pg[:, 6:9]) + tgt[:, 2:3] * pg[:, 9:12]
            kx = np.clip(np.floor((local[:, 0] - pg[:, 12]) / pg[:, 13]), 0, n - 1)
            ky = np.clip(np.floor((local[:, 1] - pg[:, 14]) / pg[:, 15]), 0, n - 1)
            own = (kx * n + ky) == (q % (n * n))
            g, local = g[own], local[own]
            pg = bounds[g]
            x, y, z = local[:, 0], local[:, 1], local[:, 2]
            hh, d_lo, d, w_half, w_out, base_lo, shift_lo = (pg[:, k] for k in range(7))
            m1 = (z > -hh) & (z < hh)
            m2 = (x > d_lo) & (x < d)
            m3 = y > -w_out
            m4 = y < -w_half
            m5 = y < w_out
            m6 = y > w_half
            m7 = (x <= d_lo) & (x > base_lo)
            m8 = (x <= base_lo) & (x > shift_lo)
            left = m1 & m2 & m3 & m4
            right = m1 & m2 & m5 & m6
            bottom = m1 & m3 & m5 & m7
            shifting = m1 & m3 & m5 & m8
            glob = left | right | bottom | shifting
            for k, m in enumerate((glob, left, right, bottom, shifting)):
                counts[k] += np.bincount(g[m], minlength=M)


def dense_collision_mask(scene_points_voxelised: np.ndarray, grasps: GraspArray | np.ndarray,
                         voxel_size: float = DEFAULT_VOXEL_SIZE, approach_dist: float = DEFAULT_APPROACH_DIST,
                         collision_thresh: float = DEFAULT_COLLISION_THRESH,
                         finger_width: float = FINGER_WIDTH, finger_length: float = FINGER_LENGTH) -> np.ndarray:
    """The official dense formulation (an (M, N, 3) array): reference for tests and benchmarks only."""
    rows = _as_rows(grasps)
    approach_dist = max(approach_dist, finger_width)
    th = _thresholds(rows, approach_dist, finger_width, finger_length, voxel_size)
    R = rows[:, 4:13].reshape(-1, 3, 3)
    T = rows[:, 13:16]
    targets = scene_points_voxelised[np.newaxis, :, :] - T[:, np.newaxis, :]
    local = np.matmul(targets, R)
    g = np.arange(rows.shape[0])[:, None]
    left, right, bottom, shifting = _region_masks(local, th, g)
    glob = left | right | bottom | shifting
    return glob.sum(axis=1) / (th["volume"] + np.float32(1e-6)) > collision_thresh
