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
four boxes; a conservative float32 cull on the grasp's thin z extent drops most of them,
and the exact float64 masks then run on the few pairs left. Memory is O(pairs in a chunk);
the masks equal the dense formulation's (tests place points on every region boundary).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from graspnet_ros import grasp_rows as gr
from graspnet_ros.grasps import GraspArray
from ros_common.voxels import voxel_centroids

FINGER_WIDTH = 0.01  # m, hard-coded in the official detector
FINGER_LENGTH = 0.06  # m
DEFAULT_VOXEL_SIZE = 0.01  # m
DEFAULT_APPROACH_DIST = 0.05  # m
DEFAULT_COLLISION_THRESH = 0.01

_GRASP_CHUNK = 256  # grasps per KD-tree query (grouped by sphere radius)
_EPS = 1e-5  # m, margin of the float32 slab cull (its rounding error is < 1e-6 m for a 2 m cloud)
_SPHERE_MARGIN = 1e-5  # m, query spheres a little larger than the boxes they bound


def _thresholds(rows: np.ndarray, approach_dist: float, fw: float, fl: float, voxel: float):
    """Per-grasp bounds and volumes, in float32 like the official code on float32 grasps."""
    f32 = np.float32
    h = rows[:, gr.HEIGHT].astype(f32)
    d = rows[:, gr.DEPTH].astype(f32)
    w = rows[:, gr.WIDTH].astype(f32)
    th = dict(
        h_half=h / f32(2),
        d_lo=d - f32(fl),
        w_half=w / f32(2),
        w_out=w / f32(2) + f32(fw),
        base_lo=d - f32(fl) - f32(fw),
        shift_lo=d - f32(fl) - f32(fw) - f32(approach_dist),
        d=d,
    )
    voxel_volume = f32(voxel**3)
    lr = h * f32(fl) * f32(fw) / voxel_volume
    bottom = h * (w + f32(2 * fw)) * f32(fw) / voxel_volume
    shifting = h * (w + f32(2 * fw)) * f32(approach_dist) / voxel_volume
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
        downsample: False to use ``scene_points`` as given (a cloud already voxelised).
    """

    def __init__(self, scene_points: np.ndarray, voxel_size: float = DEFAULT_VOXEL_SIZE,
                 finger_width: float = FINGER_WIDTH, finger_length: float = FINGER_LENGTH,
                 downsample: bool = True):
        self.finger_width = finger_width
        self.finger_length = finger_length
        self.voxel_size = voxel_size
        self.scene_points = (voxel_centroids(scene_points, voxel_size) if downsample
                             else np.asarray(scene_points, dtype=np.float64).reshape(-1, 3))
        self._tree = cKDTree(self.scene_points) if self.scene_points.shape[0] else None
        # planar float32 copy about the cloud's centre, for the float32 cull of _count
        self._origin = self.scene_points.mean(axis=0) if self.scene_points.shape[0] else np.zeros(3)
        self._p32 = np.ascontiguousarray((self.scene_points - self._origin).T, dtype=np.float32)
        self._p64 = np.ascontiguousarray(self.scene_points.T)
        extent = float(np.abs(self.scene_points - self._origin).max()) if self.scene_points.shape[0] else 0.0
        # float32 rounding of the cull is ~1e-7 of the coordinates' magnitude: margin above it
        self._cull_eps = _EPS + 2e-6 * extent

    def detect(self, grasps: GraspArray | np.ndarray, approach_dist: float = DEFAULT_APPROACH_DIST,
               collision_thresh: float = DEFAULT_COLLISION_THRESH, return_ious: bool = False):
        """Boolean (M,) mask, True = collision; with ``return_ious`` also
        ``[global, left, right, bottom, shifting]`` IoU arrays (M,)."""
        rows = gr.as_rows(grasps)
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

        A KD-tree returns, per chunk of grasps, the scene points inside each grasp's
        bounding sphere of its union box (x in (shift_lo, depth), |y| < w/2 + fw,
        |z| < h/2). A float32 cull on the local z (the box is a thin slab, which removes
        most pairs) keeps the pairs within _EPS of the slab; its rounding error is below
        1e-6 m, so no pair of the box is lost. The exact float64 local coordinates and the
        region tests of the official code then run on the survivors only.
        """
        M = rows.shape[0]
        R, T = gr.rotations(rows), gr.translations(rows)
        x_lo = th["shift_lo"].astype(np.float64)
        x_hi = th["d"].astype(np.float64)
        y_half = th["w_out"].astype(np.float64)
        z_half = th["h_half"].astype(np.float64)
        # sphere around the box centre (local (x_lo + x_hi) / 2, 0, 0)
        centres = T + R[:, :, 0] * (0.5 * (x_lo + x_hi))[:, None]
        radius = np.sqrt((0.5 * (x_hi - x_lo)) ** 2 + y_half**2 + z_half**2) + _SPHERE_MARGIN
        # float32 local z about the cloud's centre: z = (p - o) . R[:, :, 2] + (o - T) . R[:, :, 2]
        p32 = self._p32
        zrow = np.empty((4, M), np.float32)
        zrow[0:3] = R[:, :, 2].T
        zrow[3] = np.einsum("mj,mj->m", self._origin[None, :] - T, R[:, :, 2])
        zlim = (z_half + self._cull_eps).astype(np.float32)
        # planar float64 pose for the exact stage (rows of R, then T)
        pose = np.ascontiguousarray(np.concatenate([rows[:, gr.ROTATION], T], axis=1).T)
        bnames = ("h_half", "d_lo", "d", "w_half", "w_out", "base_lo", "shift_lo")
        bounds = np.stack([th[k].astype(np.float64) for k in bnames])
        P = self._p64
        by_radius = np.argsort(radius, kind="stable")
        for s in range(0, M, _GRASP_CHUNK):
            gsel = by_radius[s : s + _GRASP_CHUNK]
            sub = cKDTree(centres[gsel]).sparse_distance_matrix(self._tree, float(radius[gsel].max()),
                                                               output_type="ndarray")
            if sub.shape[0] == 0:
                continue
            g = gsel[sub["i"]]
            j = sub["j"]
            pj = np.take(p32, j, axis=1)
            zr = np.take(zrow, g, axis=1)
            lz = pj[0] * zr[0]
            lz += pj[1] * zr[1]
            lz += pj[2] * zr[2]
            lz += zr[3]
            np.abs(lz, out=lz)
            keep = np.flatnonzero(lz <= zlim[g])
            g, j = g[keep], j[keep]
            # exact float64 local coordinates (the formula and order of the dense code path)
            pg = np.take(pose, g, axis=1)
            pp = np.take(P, j, axis=1)
            t0, t1, t2 = pp[0] - pg[9], pp[1] - pg[10], pp[2] - pg[11]
            x = (t0 * pg[0] + t1 * pg[3]) + t2 * pg[6]
            y = (t0 * pg[1] + t1 * pg[4]) + t2 * pg[7]
            z = (t0 * pg[2] + t1 * pg[5]) + t2 * pg[8]
            hh, d_lo, d, w_half, w_out, base_lo, shift_lo = np.take(bounds, g, axis=1)
            m1 = (z > -hh) & (z < hh)
            m135 = m1 & (y > -w_out) & (y < w_out)
            m2 = (x > d_lo) & (x < d)
            left = m135 & m2 & (y < -w_half)
            right = m135 & m2 & (y > w_half)
            bottom = m135 & (x <= d_lo) & (x > base_lo)
            shifting = m135 & (x <= base_lo) & (x > shift_lo)
            # one bincount over (grasp, region membership pattern)
            code = left.astype(np.int64)
            code += right * 2
            code += bottom * 4
            code += shifting * 8
            code += g * 16
            per = np.bincount(code, minlength=16 * M).reshape(M, 16)
            pat = np.arange(16)
            counts[0] += per[:, 1:].sum(axis=1)
            for k in range(4):
                counts[k + 1] += per[:, (pat >> k) & 1 == 1].sum(axis=1)


def dense_collision_mask(scene_points_voxelised: np.ndarray, grasps: GraspArray | np.ndarray,
                         voxel_size: float = DEFAULT_VOXEL_SIZE, approach_dist: float = DEFAULT_APPROACH_DIST,
                         collision_thresh: float = DEFAULT_COLLISION_THRESH,
                         finger_width: float = FINGER_WIDTH, finger_length: float = FINGER_LENGTH) -> np.ndarray:
    """The official dense formulation (an (M, N, 3) array): reference for tests and benchmarks only."""
    rows = gr.as_rows(grasps)
    approach_dist = max(approach_dist, finger_width)
    th = _thresholds(rows, approach_dist, finger_width, finger_length, voxel_size)
    R, T = gr.rotations(rows), gr.translations(rows)
    targets = scene_points_voxelised[np.newaxis, :, :] - T[:, np.newaxis, :]
    local = np.matmul(targets, R)
    g = np.arange(rows.shape[0])[:, None]
    left, right, bottom, shifting = _region_masks(local, th, g)
    glob = left | right | bottom | shifting
    return glob.sum(axis=1) / (th["volume"] + np.float32(1e-6)) > collision_thresh
