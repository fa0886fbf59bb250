"""Judges given grasp poses by the labels' own rule, against a scene's complete geometry.

graspnetAPI scores a prediction by computing force closure and collision at the predicted
pose itself, not by looking up the nearest label. This does the same with
labels.GraspLabeler run at the grasp's exact rotation, depth and point: the friction level
of its antipodal contacts on the object under the grasp point (the object whose surface lies
nearest, within `max_point_dist`), 0 when they are not antipodal, the object is wider than
the opening, or the open gripper would hit the table or any object. The template judge of
metrics.py can only credit a grasp whose nearest template (15 deg angle bins, 300 views) at
the nearest labelled point (within 1 cm) is good; this one has no such rounding.
"""

from __future__ import annotations

import numpy as np

from .labels import DEPTHS, GraspLabeler, LabelConfig, SceneGeometry
from .metrics import good, precision_at_k, ranked
from .scenes import object_surface


def scene_geometry(meta: dict, spacing: float = 0.005, seed: int = 0) -> SceneGeometry:
    """Complete surface geometry of a generated scene from its metadata (objects, poses)."""
    from panda_sim.world import ObjectSpec

    rng = np.random.default_rng(seed)
    P, N, O = [], [], []
    for i, o in enumerate(meta["objects"]):
        spec = ObjectSpec(name=o["name"], shape=o["shape"], size=tuple(o["size"]),
                          position=(0.0, 0.0, 0.0), mesh=o.get("mesh"))
        p, n = object_surface(spec, np.asarray(o["pose"], dtype=np.float64), spacing, rng)
        P.append(p)
        N.append(n)
        O.append(np.full(len(p), i))
    return SceneGeometry(np.concatenate(P), np.concatenate(N), np.concatenate(O), meta["table_z"])


def judge_poses(rows_world: np.ndarray, geom: SceneGeometry, cfg: LabelConfig | None = None,
                max_point_dist: float = 0.01) -> np.ndarray:
    """(M,) uint8 friction level (index into MU_LEVELS + 1; 0 = no grasp) of grasp rows
    (M, 17), graspnetAPI layout, world frame; depths are taken on the label grid (0.01 m)."""
    rows = np.asarray(rows_world, dtype=np.float64).reshape(-1, 17)
    cfg = cfg or LabelConfig()
    levels = np.zeros(len(rows), np.uint8)
    if len(rows) == 0:
        return levels
    dist, nearest = geom.tree.query(rows[:, 13:16])
    depth_idx = np.clip(np.round(rows[:, 3] / DEPTHS[0]).astype(np.int64) - 1, 0, len(cfg.depths) - 1)
    for i, row in enumerate(rows):
        if dist[i] > max_point_dist:
            continue
        g = row[13:16]
        labeler = GraspLabeler(cfg, rotations=row[4:13].reshape(1, 3, 3))
        near = np.asarray(geom.tree.query_ball_point(g, labeler.near_radius), dtype=np.int64)
        far = np.asarray(geom.coarse_tree.query_ball_point(g, labeler.far_radius), dtype=np.int64)
        quality, collision, _ = labeler.label_point(geom, g, None, int(geom.obj[nearest[i]]), near, far)
        d = depth_idx[i]
        levels[i] = 0 if collision[0, 0, d] else quality[0, 0, d]
    return levels


def rows_to_world(rows_cam: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """Grasp rows (M, 17) from the camera frame to the world frame."""
    rows = np.array(rows_cam, dtype=np.float64).reshape(-1, 17)
    R = T_world_cam[:3, :3]
    rows[:, 4:13] = (R @ rows[:, 4:13].reshape(-1, 3, 3)).reshape(-1, 9)
    rows[:, 13:16] = rows[:, 13:16] @ R.T + T_world_cam[:3, 3]
    return rows


def evaluate_poses(rows_cam: np.ndarray, T_world_cam: np.ndarray, geom: SceneGeometry,
                   ks=(1, 10), nms: bool = True, strict_mu: float | None = None) -> dict:
    """Precision@k of one view's grasps (M, 17, camera frame), each judged once at its own
    pose; with strict_mu also strict_pose_precision@k (friction mu <= strict_mu)."""
    arr = ranked(rows_cam, nms)[:max(ks)]
    levels = judge_poses(rows_to_world(arr, T_world_cam), geom)
    out = {f"pose_precision@{k}": precision_at_k(arr, good(levels), k) for k in ks}
    if strict_mu is not None:
        out.update({f"strict_pose_precision@{k}": precision_at_k(arr, good(levels, strict_mu), k)
                    for k in ks})
    return out
