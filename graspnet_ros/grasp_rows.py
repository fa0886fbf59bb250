"""The 17-number grasp row (graspnetAPI's layout) and plain accessors over (M, 17) arrays.

A row is ``[score, width, height, depth, R (9, row-major), t (3), object_id]``: R's column 0
is the approach axis (into the object), column 1 the closing axis (the width is measured
along it), column 2 the finger-thickness axis; t is the grasp point [m]. Every other
module reads and writes rows through these names, so the layout lives here only.
"""

from __future__ import annotations

import numpy as np

ROW_LEN = 17
SCORE, WIDTH, HEIGHT, DEPTH = 0, 1, 2, 3
ROTATION = slice(4, 13)
TRANSLATION = slice(13, 16)
OBJECT_ID = 16


def as_rows(grasps) -> np.ndarray:
    """(M, 17) float64 of a GraspArray (anything with `to_array`), one row, or an (M, 17)
    array-like; raises ValueError for any other shape."""
    if hasattr(grasps, "to_array"):
        grasps = grasps.to_array()
    a = np.asarray(grasps, dtype=np.float64)
    if a.size == 0:
        return empty_rows()
    if a.ndim == 1 and a.shape[0] == ROW_LEN:
        return a[None]
    if a.ndim != 2 or a.shape[1] != ROW_LEN:
        raise ValueError(f"grasps must be (M, {ROW_LEN}), got {a.shape}")
    return a


def empty_rows() -> np.ndarray:
    return np.zeros((0, ROW_LEN))


def rotations(rows: np.ndarray) -> np.ndarray:
    """(M, 3, 3) grasp rotations (a view when rows is a float64 array)."""
    return rows[:, ROTATION].reshape(-1, 3, 3)


def translations(rows: np.ndarray) -> np.ndarray:
    """(M, 3) grasp points [m]."""
    return rows[:, TRANSLATION]


def make_rows(score, width, depth, R, t, height: float = 0.02, object_id: int = -1) -> np.ndarray:
    """(M, 17) rows from per-grasp scores, widths [m], depths [m], (M,3,3) R and (M,3) t."""
    R = np.asarray(R, dtype=np.float64).reshape(-1, 9)
    rows = np.zeros((len(R), ROW_LEN))
    rows[:, SCORE], rows[:, WIDTH], rows[:, DEPTH] = score, width, depth
    rows[:, HEIGHT], rows[:, OBJECT_ID] = height, object_id
    rows[:, ROTATION] = R
    rows[:, TRANSLATION] = np.asarray(t, dtype=np.float64).reshape(-1, 3)
    return rows


def transform_rows(rows: np.ndarray, T: np.ndarray) -> np.ndarray:
    """A copy of the rows moved by the rigid 4x4 transform T (R' = T_R R, t' = T_R t + T_t)."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"T must be 4x4, got {T.shape}")
    out = as_rows(rows).copy()
    out[:, ROTATION] = np.einsum("ij,mjk->mik", T[:3, :3], rotations(out)).reshape(-1, 9)
    out[:, TRANSLATION] = translations(out) @ T[:3, :3].T + T[:3, 3]
    return out
