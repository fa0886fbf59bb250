"""Top-K precision of predicted grasps, judged by the labels of the view.

A predicted grasp (camera frame, graspnetAPI row) is a success when
- a grasp point of the view lies within `point_dist` (1 cm) of its translation,
- at that point the label of the nearest template grasp is positive: view = the template
  nearest to -approach, angle class = the in-plane angle of its closing axis in that
  template's frame (mod pi), depth class = round(depth / 0.01) - 1,
- and that label's friction level is <= max_mu (default 1.2: any labelled level; the sim
  grips with friction 1.0 objects x 1.5 pads).
Labels already contain collisions with the whole scene, so a grasp that hits the table or
a neighbour is a failure. Precision@K = successes among the K best-scored grasps (after
NMS unless disabled) / min(K, number of grasps); a view without grasps scores 0.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from graspnet_ros import grasp_rows as gr
from graspnet_train.labels import DEPTHS, MU_LEVELS, NUM_ANGLE, template_rotations

_R = template_rotations()
_APPROACH = _R[:, 0, :, 0]
_Y0 = _R[:, 0, :, 1]
_Z0 = _R[:, 0, :, 2]


def grasp_template_index(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(view, angle, depth) template indices of grasp rows (M, 17)."""
    R = gr.rotations(rows)
    a = R[:, :, 0]
    v = np.argmax(a @ _APPROACH.T, axis=1)
    y = R[:, :, 1]
    theta = np.arctan2(np.einsum("mk,mk->m", y, _Z0[v]), np.einsum("mk,mk->m", y, _Y0[v]))
    k = np.round(np.mod(theta, np.pi) / (np.pi / NUM_ANGLE)).astype(np.int64) % NUM_ANGLE
    d = np.clip(np.round(rows[:, gr.DEPTH] / DEPTHS[0]).astype(np.int64) - 1, 0, len(DEPTHS) - 1)
    return v, k, d


def judge_grasps(rows: np.ndarray, grasp_points: np.ndarray, grasp_level: np.ndarray,
                 point_dist: float = 0.01, max_mu: float = MU_LEVELS[-1]) -> np.ndarray:
    """(M,) bool: success of each grasp row against the view's labels (camera frame)."""
    rows = gr.as_rows(rows)
    if len(rows) == 0 or len(grasp_points) == 0:
        return np.zeros(len(rows), bool)
    dist, p = cKDTree(np.asarray(grasp_points)).query(gr.translations(rows))
    v, k, d = grasp_template_index(rows)
    return (dist <= point_dist) & good(np.asarray(grasp_level)[p, v, k, d], max_mu)


def good(levels: np.ndarray, max_mu: float = MU_LEVELS[-1]) -> np.ndarray:
    """(M,) bool: label levels of a grasp (0 = none) at friction mu <= max_mu."""
    max_level = int(np.searchsorted(MU_LEVELS, max_mu + 1e-9))
    return (levels > 0) & (levels <= max_level)


def precision_at_k(rows_sorted: np.ndarray, success: np.ndarray, k: int) -> float:
    """Precision of the first k rows (already sorted best first)."""
    n = min(k, len(rows_sorted))
    return float(success[:n].mean()) if n > 0 else 0.0


def precision_by_rank(rank_good: list[list[bool]], k: int) -> list[float | None]:
    """Per rank r < k: the share of views whose r-th best grasp is good, over the views that
    have one (None when none does). Says whether the score ranking carries information: a
    falling curve means fewer, higher-scored grasps would be more often good."""
    out: list[float | None] = []
    for r in range(k):
        at_r = [flags[r] for flags in rank_good if len(flags) > r]
        out.append(float(np.mean(at_r)) if at_r else None)
    return out


def ranked(rows: np.ndarray, nms: bool = True) -> np.ndarray:
    """Grasp rows (M, 17) best first, after NMS unless disabled: what precision@k counts."""
    from graspnet_ros.grasps import GraspArray

    gg = GraspArray(gr.as_rows(rows))
    return (gg.nms() if nms and len(gg) else gg.sorted_by_score()).to_array()


def evaluate_predictions(rows: np.ndarray, grasp_points: np.ndarray, grasp_level: np.ndarray,
                         ks=(1, 10), nms: bool = True, max_mu: float = MU_LEVELS[-1]) -> dict:
    """Precision@k for one view's decoded grasps (M, 17), camera frame."""
    arr = ranked(rows, nms)
    ok = judge_grasps(arr, grasp_points, grasp_level, max_mu=max_mu)
    out = {f"precision@{k}": precision_at_k(arr, ok, k) for k in ks}
    out["num_grasps"] = len(arr)
    return out


FLAT_M = 0.02  # objects standing lower than this above the table count as flat


def objectness_by_height(seed_obj: np.ndarray, seed_is_object: np.ndarray,
                         object_height_m: np.ndarray, flat_m: float = FLAT_M) -> dict[str, int]:
    """Seed counts for objectness recall split by object height: how many seeds lie on flat
    objects (< flat_m tall) and on the others, and how many of each the network called an
    object. seed_obj (S,) object index per seed (-1 = table); seed_is_object (S,) bool
    prediction; object_height_m (n_objects,) top above the table [m]. Sum over views, then
    divide: a view's few flat seeds would weigh as much as another's many in a mean."""
    seed_obj = np.asarray(seed_obj)
    on = seed_obj >= 0
    flat = np.zeros_like(on)
    flat[on] = np.asarray(object_height_m)[seed_obj[on]] < flat_m
    hit = np.asarray(seed_is_object, bool)
    return {"seeds_flat": int(flat.sum()), "hits_flat": int((flat & hit).sum()),
            "seeds_other": int((on & ~flat).sum()), "hits_other": int((on & ~flat & hit).sum())}
