"""Per-row and per-column reductions of (N, 3) point arrays, computed one column at a time.

numpy reduces over a short last axis (`a.all(axis=1)`, `a.min(axis=0)` on an (N, 3) array)
about ten times slower than over a contiguous one: on a 307 200-point camera cloud (2 CPU
cores), `np.isfinite(p).all(axis=1)` takes 6.0 ms against 0.3 ms here, `p.min(axis=0)`
10.5 ms against 0.5 ms, and `np.linalg.norm(p, axis=1)` 7.3 ms against about 2 ms. Each
function gives exactly numpy's result (the norm adds the squares in the same order), so
the callers' outputs are bit for bit what they were.
"""

from __future__ import annotations

import numpy as np


def _columns(a: np.ndarray) -> list[np.ndarray]:
    a = np.asarray(a)
    if a.ndim != 2:
        raise ValueError(f"need an (N, C) array, got shape {a.shape}")
    return [a[:, k] for k in range(a.shape[1])]


def finite_rows(a: np.ndarray) -> np.ndarray:
    """(N,) bool: the rows whose every value is finite (np.isfinite(a).all(axis=1))."""
    cols = _columns(a)
    mask = np.isfinite(cols[0]) if cols else np.ones(len(a), bool)
    for c in cols[1:]:
        mask &= np.isfinite(c)
    return mask


def zero_rows(a: np.ndarray) -> np.ndarray:
    """(N,) bool: the rows that are exactly 0 in every column ((a == 0).all(axis=1))."""
    cols = _columns(a)
    mask = cols[0] == 0 if cols else np.ones(len(a), bool)
    for c in cols[1:]:
        mask &= c == 0
    return mask


def rows_in_box(a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) bool: the rows with lo <= a <= hi in every column (bounds kept), as
    np.all((a >= lo) & (a <= hi), axis=1) computes it."""
    cols = _columns(a)
    lo, hi = np.broadcast_to(lo, len(cols)), np.broadcast_to(hi, len(cols))
    mask = np.ones(len(a), bool)
    for c, low, high in zip(cols, lo, hi):
        mask &= (c >= low) & (c <= high)
    return mask


def row_norms(a: np.ndarray) -> np.ndarray:
    """(N,) Euclidean norm of each row, as np.linalg.norm(a, axis=1) computes it."""
    cols = _columns(a)
    total = cols[0] * cols[0]
    for c in cols[1:]:
        total += c * c
    return np.sqrt(total)


def column_min(a: np.ndarray) -> np.ndarray:
    """(C,) the smallest value of each column (a.min(axis=0)); a has at least one row."""
    return np.array([c.min() for c in _columns(a)], dtype=np.asarray(a).dtype)


def column_max(a: np.ndarray) -> np.ndarray:
    """(C,) the largest value of each column (a.max(axis=0)); a has at least one row."""
    return np.array([c.max() for c in _columns(a)], dtype=np.asarray(a).dtype)
