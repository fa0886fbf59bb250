"""Detector-side point-cloud helpers: the world-frame crop box and cloud files (.npy, .ply)."""

from __future__ import annotations

import numpy as np

from ros_common.columns import rows_in_box


def crop_box_mask(points: np.ndarray, lower, upper, T: np.ndarray | None = None) -> np.ndarray:
    """Boolean mask of the points inside the axis-aligned box [lower, upper] (bounds kept).

    With T (4x4), the box is in the frame T maps the points into: the mask is that of
    transform_points(points, T) without materialising the transformed cloud (one axis at a
    time, float32), which is what the detector does with a camera-frame cloud and a
    world-frame box."""
    pts = np.asarray(points).reshape(-1, 3)
    lo = np.asarray(lower, dtype=np.float64).reshape(3)
    hi = np.asarray(upper, dtype=np.float64).reshape(3)
    if T is None:
        return rows_in_box(pts, lo, hi)
    T = np.asarray(T, dtype=np.float64)
    R = T[:3, :3].astype(np.float32)
    t = T[:3, 3].astype(np.float32)
    p = np.asarray(pts, dtype=np.float32)
    mask = np.ones(len(p), bool)
    for k in range(3):
        w = p @ R[k]
        w += t[k]
        mask &= (w >= lo[k]) & (w <= hi[k])
    return mask


def load_cloud_file(path: str) -> np.ndarray:
    """(N, 3) float32 from a .npy (N x >=3, extra columns ignored) or .ply file."""
    if path.endswith(".npy"):
        arr = np.load(path)
        return np.asarray(arr, dtype=np.float32).reshape(arr.shape[0], -1)[:, :3]
    if path.endswith(".ply"):
        import open3d as o3d

        return np.asarray(o3d.io.read_point_cloud(path).points, dtype=np.float32)
    raise ValueError(f"unsupported cloud file (need .npy or .ply): {path}")
