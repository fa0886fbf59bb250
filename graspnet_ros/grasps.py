"""GraspArray: an immutable container over (M, 17) grasp rows (graspnet_ros.grasp_rows), and NMS.

Every operation returns a new container and never changes its input, unlike graspnetAPI
where ``nms()`` copies but ``sort_by_score()`` sorts in place.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from graspnet_ros import grasp_rows as gr

NMS_TRANSLATION_THRESH = 0.03  # m
NMS_ROTATION_THRESH_DEG = 30.0


@dataclass(frozen=True)
class Grasp:
    """One grasp (a copy of one row)."""

    score: float
    width: float
    height: float
    depth: float
    rotation: np.ndarray  # (3,3)
    translation: np.ndarray  # (3,)
    object_id: int

    @classmethod
    def from_row(cls, row: np.ndarray) -> Grasp:
        return cls(float(row[gr.SCORE]), float(row[gr.WIDTH]), float(row[gr.HEIGHT]),
                   float(row[gr.DEPTH]), row[gr.ROTATION].reshape(3, 3).copy(),
                   row[gr.TRANSLATION].copy(), int(row[gr.OBJECT_ID]))

    @property
    def approach(self) -> np.ndarray:
        return self.rotation[:, 0]

    @property
    def closing_axis(self) -> np.ndarray:
        return self.rotation[:, 1]

    def as_row(self) -> np.ndarray:
        return gr.make_rows(self.score, self.width, self.depth, self.rotation, self.translation,
                            self.height, self.object_id)[0]


class GraspArray:
    """Immutable (M, 17) float64 grasp table; every method returns a new GraspArray."""

    __slots__ = ("_a",)

    def __init__(self, array: np.ndarray | None = None):
        a = gr.empty_rows() if array is None else np.asarray(array, dtype=np.float64)
        if a.ndim == 1 and a.shape[0] == gr.ROW_LEN:
            a = a[None]
        if a.ndim != 2 or a.shape[1] != gr.ROW_LEN:
            raise ValueError(f"grasp array must be (M, {gr.ROW_LEN}), got {a.shape}")
        a = a.copy()
        a.setflags(write=False)
        self._a = a

    # construction / export ------------------------------------------------------------
    @classmethod
    def from_array(cls, array: np.ndarray) -> GraspArray:
        return cls(array)

    @classmethod
    def empty(cls) -> GraspArray:
        return cls()

    @classmethod
    def concatenate(cls, parts: list[GraspArray]) -> GraspArray:
        return cls(np.concatenate([p._a for p in parts], axis=0) if parts else None)

    def to_array(self) -> np.ndarray:
        """A writable copy of the (M, 17) table."""
        return self._a.copy()

    # sequence protocol ----------------------------------------------------------------
    def __len__(self) -> int:
        return self._a.shape[0]

    def __getitem__(self, key) -> Grasp | GraspArray:
        if isinstance(key, (int, np.integer)):
            return Grasp.from_row(self._a[key])
        return GraspArray(self._a[key])

    def __iter__(self) -> Iterator[Grasp]:
        for row in self._a:
            yield Grasp.from_row(row)

    def __repr__(self) -> str:
        top = f", top score {self.scores.max():.4f}" if len(self) else ""
        return f"GraspArray({len(self)} grasps{top})"

    # columns (read-only views) --------------------------------------------------------
    @property
    def scores(self) -> np.ndarray:
        return self._a[:, gr.SCORE]

    @property
    def widths(self) -> np.ndarray:
        return self._a[:, gr.WIDTH]

    @property
    def heights(self) -> np.ndarray:
        return self._a[:, gr.HEIGHT]

    @property
    def depths(self) -> np.ndarray:
        return self._a[:, gr.DEPTH]

    @property
    def rotations(self) -> np.ndarray:
        return gr.rotations(self._a)

    @property
    def translations(self) -> np.ndarray:
        return gr.translations(self._a)

    @property
    def object_ids(self) -> np.ndarray:
        return self._a[:, gr.OBJECT_ID]

    # operations -----------------------------------------------------------------------
    def sorted_by_score(self, descending: bool = True) -> GraspArray:
        """Stable sort by score (ties keep their current order)."""
        key = -self.scores if descending else self.scores
        return GraspArray(self._a[np.argsort(key, kind="stable")])

    def top_k(self, k: int) -> GraspArray:
        """The k best by score, score-descending."""
        return self.sorted_by_score()[: max(int(k), 0)]

    def nms(self, translation_thresh: float = NMS_TRANSLATION_THRESH,
            rotation_thresh_deg: float = NMS_ROTATION_THRESH_DEG) -> GraspArray:
        """Greedy NMS in score order; result is score-descending. See :func:`nms_keep`."""
        keep = nms_keep(self._a, translation_thresh, math.radians(rotation_thresh_deg))
        return GraspArray(self._a[keep])

    def transformed(self, T: np.ndarray) -> GraspArray:
        """All grasps moved by the rigid 4x4 transform T (R' = T_R R, t' = T_R t + T_t)."""
        return GraspArray(gr.transform_rows(self._a, T))


def nms_keep(rows: np.ndarray, translation_thresh: float = NMS_TRANSLATION_THRESH,
             rotation_thresh_rad: float = math.radians(NMS_ROTATION_THRESH_DEG)) -> np.ndarray:
    """Indices kept by greedy grasp NMS, in score-descending order.

    Semantics of ``grasp_nms.nms_grasp``: visit grasps by descending score; a grasp is
    dropped when an earlier kept one has translation distance < ``translation_thresh``
    AND rotation angle ``acos((tr(R1 R2^T) - 1) / 2)`` < ``rotation_thresh_rad`` (both
    strict, computed in float64 in the same arithmetic order). Ties in score keep index
    order (grasp_nms uses an unstable sort there).

    Only pairs closer than the translation threshold can interact, so candidate pairs
    come from a KD-tree (slightly enlarged radius), are re-checked with the exact
    formulas, and the greedy pass runs over those few neighbours.
    """
    a = np.asarray(rows, dtype=np.float64)
    m = a.shape[0]
    if m == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(-a[:, gr.SCORE], kind="stable")
    s = a[order]
    t = gr.translations(s)
    pairs = cKDTree(t).query_pairs(translation_thresh * (1 + 1e-6) + 1e-12, output_type="ndarray")
    if pairs.shape[0] == 0:
        return order
    i, j = pairs[:, 0], pairs[:, 1]
    lo, hi = np.minimum(i, j), np.maximum(i, j)  # lo has the higher score
    d = t[lo] - t[hi]
    dist = np.sqrt(((d[:, 0] * d[:, 0]) + d[:, 1] * d[:, 1]) + d[:, 2] * d[:, 2])
    r1 = gr.rotations(s[lo])
    r2 = gr.rotations(s[hi])
    # trace(R1 @ R2^T) = sum_i sum_k R1[i,k] R2[i,k], summed like the C++ loops
    diag = [((r1[:, q, 0] * r2[:, q, 0]) + r1[:, q, 1] * r2[:, q, 1]) + r1[:, q, 2] * r2[:, q, 2]
            for q in range(3)]
    trace = np.clip((diag[0] + diag[1]) + diag[2], -1.0, 3.0)
    angle = np.arccos(0.5 * (trace - 1.0))
    dup = (dist < translation_thresh) & (angle < rotation_thresh_rad)
    lo, hi = lo[dup], hi[dup]
    if lo.size == 0:
        return order
    srt = np.lexsort((hi, lo))
    lo, hi = lo[srt], hi[srt]
    starts = np.searchsorted(lo, np.arange(m + 1))
    removed = np.zeros(m, dtype=bool)
    has = np.flatnonzero(starts[1:] > starts[:-1])
    for p in has.tolist():
        if not removed[p]:
            removed[hi[starts[p] : starts[p + 1]]] = True
    return order[~removed]
