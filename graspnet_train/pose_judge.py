"""Judges given grasp poses by the labels' own rule, against a scene's complete geometry.

graspnetAPI scores a prediction by computing force closure and collision at the predicted
pose itself, not by looking up the nearest label. This does the same with
labels.GraspLabeler run at the grasp's exact rotation, depth and point: the friction level
of its antipodal contacts on the object under the grasp point (the object whose surface lies
nearest, within `max_point_dist`), 0 when they are not antipodal, the object is wider than
the opening, or the open gripper would hit the table or any object. The template judge of
metrics.py can only credit a grasp whose nearest template (15 deg angle bins, 300 views) at
the nearest labelled point (within 1 cm) is good; this one has no such rounding.
diagnose_poses also says why a bad grasp is bad (OUTCOMES), by trying the label grid's other
angles and depths at the same point: what a model's trainer needs to know next.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from graspnet_ros import grasp_rows as gr
from graspnet_train.labels import DEPTHS, NUM_ANGLE, GraspLabeler, LabelConfig, SceneGeometry
from graspnet_train.metrics import good, precision_at_k, ranked
from graspnet_train.scenes import object_surface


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


# Why a grasp is judged as it is, most useful first: "good"; good at another of the label
# depths (same point and rotation); good at another in-plane angle (same point and
# approach); the gripper collides at every angle and depth of this approach; no antipodal
# contacts at any of them; or no object surface within max_point_dist.
OUTCOMES = ("good", "wrong_depth", "wrong_angle", "collision", "not_antipodal", "off_surface")


def judge_poses(rows_world: np.ndarray, geom: SceneGeometry, cfg: LabelConfig | None = None,
                max_point_dist: float = 0.01) -> np.ndarray:
    """(M,) uint8 friction level (index into MU_LEVELS + 1; 0 = no grasp) of grasp rows
    (M, 17), graspnetAPI layout, world frame; depths are taken on the label grid (0.01 m)."""
    return _judge(rows_world, geom, cfg, max_point_dist, in_plane_angles=1)[0]


def diagnose_poses(rows_world: np.ndarray, geom: SceneGeometry, cfg: LabelConfig | None = None,
                   max_point_dist: float = 0.01) -> tuple[np.ndarray, list[str]]:
    """judge_poses' levels and, per grasp, its OUTCOMES entry: what would have made a bad
    grasp good (the label grid's 12 in-plane angles and 4 depths are tried at its point)."""
    return _judge(rows_world, geom, cfg, max_point_dist, in_plane_angles=NUM_ANGLE)


def _judge(rows_world, geom, cfg, max_point_dist, in_plane_angles):
    rows = gr.as_rows(rows_world)
    cfg = cfg or LabelConfig()
    levels = np.zeros(len(rows), np.uint8)
    outcomes = ["off_surface"] * len(rows)
    if len(rows) == 0:
        return levels, outcomes
    dist, nearest = geom.tree.query(gr.translations(rows))
    depth_idx = np.clip(np.round(rows[:, gr.DEPTH] / DEPTHS[0]).astype(np.int64) - 1, 0, len(cfg.depths) - 1)
    angles = np.arange(in_plane_angles)[:, None] * np.pi / NUM_ANGLE
    spins = Rotation.from_euler("x", angles).as_matrix()               # about the approach
    for i, row in enumerate(rows):
        if dist[i] > max_point_dist:
            continue
        g, R = row[gr.TRANSLATION], row[gr.ROTATION].reshape(3, 3)
        # rotations about the approach axis (the rotation's first column); index 0 is R itself
        labeler = GraspLabeler(cfg, rotations=R @ spins)
        near = np.asarray(geom.tree.query_ball_point(g, labeler.near_radius), dtype=np.int64)
        far = np.asarray(geom.coarse_tree.query_ball_point(g, labeler.far_radius), dtype=np.int64)
        quality, collision, _ = labeler.label_point(geom, g, None, int(geom.obj[nearest[i]]), near, far)
        quality, collision = quality[:, 0], collision[:, 0]                 # (angles, depths)
        d = depth_idx[i]
        levels[i] = 0 if collision[0, d] else quality[0, d]
        outcomes[i] = _outcome(quality > 0, collision, d)
    return levels, outcomes


def _outcome(antipodal: np.ndarray, collision: np.ndarray, d: int) -> str:
    """OUTCOMES entry from (angles, depths) masks; row 0 is the grasp's own angle."""
    ok = antipodal & ~collision
    if ok[0, d]:
        return "good"
    if ok[0].any():
        return "wrong_depth"
    if ok.any():
        return "wrong_angle"
    return "collision" if (antipodal & collision).any() or collision[0, d] else "not_antipodal"


def rows_to_world(rows_cam: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """Grasp rows (M, 17) from the camera frame to the world frame."""
    return gr.transform_rows(rows_cam, T_world_cam)


def evaluate_poses(rows_cam: np.ndarray, T_world_cam: np.ndarray, geom: SceneGeometry,
                   ks=(1, 10), nms: bool = True, strict_mu: float | None = None) -> dict:
    """Precision@k of one view's grasps (M, 17, camera frame), each judged once at its own
    pose; with strict_mu also strict_pose_precision@k (friction mu <= strict_mu); and
    outcome_<name>: how many of the best max(ks) grasps ended in each OUTCOMES entry; and
    rank_good: whether each of those grasps, best first, is good (metrics.precision_by_rank)."""
    arr = ranked(rows_cam, nms)[:max(ks)]
    levels, outcomes = diagnose_poses(rows_to_world(arr, T_world_cam), geom)
    out = {f"pose_precision@{k}": precision_at_k(arr, good(levels), k) for k in ks}
    out["rank_good"] = good(levels).tolist()
    out.update({f"outcome_{o}": outcomes.count(o) for o in OUTCOMES})
    if strict_mu is not None:
        out.update({f"strict_pose_precision@{k}": precision_at_k(arr, good(levels, strict_mu), k)
                    for k in ks})
    return out
