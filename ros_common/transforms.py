"""Rigid 4x4 transforms applied to (N,3) point arrays."""

from __future__ import annotations

import numpy as np


def transform_points(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(N,3) points mapped by the 4x4 rigid transform T (p' = R p + t), as float32.

    Computed in float32 (the clouds' precision: ~0.1 um at 1 m); an exact identity returns
    a float32 copy unchanged."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"expected a 4x4 transform, got shape {T.shape}")
    pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    if np.array_equal(T, np.eye(4)):
        return pts.copy()
    out = pts @ T[:3, :3].T.astype(np.float32)
    out += T[:3, 3].astype(np.float32)
    return out


def invert_transform(T: np.ndarray) -> np.ndarray:
    """Inverse of a 4x4 rigid transform (R^T, -R^T t)."""
    T = np.asarray(T, dtype=np.float64)
    inv = np.eye(4)
    inv[:3, :3] = T[:3, :3].T
    inv[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return inv
