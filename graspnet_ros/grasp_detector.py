"""GraspDetector: camera-frame cloud -> scored, collision-free, de-duplicated top-K grasps.

Pipeline (no ROS): drop NaN/Inf -> voxel 0.005 m + sample to ``num_point`` (pad by
resampling, never zeros) -> GraspNet -> pred_decode (object seeds: the network's objectness,
plus, given the support plane, every seed over ``min_object_height`` above it; support_plane.py)
-> collision filter on the full cloud
(the open Panda hand by default, hand_collision.py; or graspnet-baseline's model-free
filter, collision.py) -> NMS -> sort -> top-K. Every stage is timed and the candidate
counts are kept, so a node can log one diagnostic line per frame.
"""

from __future__ import annotations

import functools
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from graspnet_ros import grasp_rows as gr
from graspnet_ros.collision import ModelFreeCollisionDetector
from graspnet_ros.detector_params import COLLISION_MODELS
from graspnet_ros.grasps import GraspArray
from graspnet_ros.hand_collision import HandCollisionFilter
from graspnet_ros.model.checkpoint import LoadReport, load_checkpoint
from graspnet_ros.model.decode import pred_decode
from graspnet_ros.model.graspnet import GraspNet
from graspnet_ros.support_plane import heights_above
from ros_common.columns import finite_rows
from ros_common.voxels import voxel_centroids

MIN_POINTS = 64  # below this a frame yields no grasps
_CHECK_CHUNK = 64  # grasps collision-checked at a time, best score first
DEPTH_STEP_M = 0.005  # a colliding grasp is tried this much shallower at a time
# Cloud points within this height of the support plane count as the table for the depth
# ladder (the executor's table_clearance_m); depth noise keeps table points within ~2 mm.
TABLE_BAND_M = 0.005


class RandomWeightsRefused(RuntimeError):
    """No checkpoint was given and random weights were not explicitly allowed."""


@dataclass
class DetectorConfig:
    """Detector parameters (lengths in metres)."""

    num_point: int = 20000
    voxel_size: float = 0.005
    top_k: int = 10
    run_collision: bool = True
    collision_model: str = "panda"   # COLLISION_MODELS
    hand_voxel_size: float = 0.005   # panda: cloud voxel of the hand filter
    hand_max_points: int = 0         # panda: more cloud points than this inside the hand collide
    # panda: a grasp colliding at its depth is tried shallower down to this (the executor's
    # min_depth_m); 0 = never
    collision_min_depth: float = 0.005
    collision_voxel_size: float = 0.01   # graspnet: the baseline filter's voxel ...
    collision_thresh: float = 0.01       # ... threshold (fraction of region volume) ...
    approach_dist: float = 0.05          # ... and approach corridor
    # seeds higher than this above the support plane (when detect() is given one) are object
    # seeds whatever the objectness head says; 0 turns the prior off
    min_object_height: float = 0.01
    nms_translation_thresh: float = 0.03
    nms_rotation_thresh_deg: float = 30.0
    device: str = "auto"
    seed: int = 0
    checkpoint_path: str | None = None
    allow_random_weights: bool = False
    num_threads: int | None = None  # CPU threads for torch; None leaves torch's default


@dataclass
class DetectionResult:
    """Grasps (score-descending, at most top_k) plus per-stage diagnostics."""

    grasps: GraspArray
    timings_ms: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    # highest objectness probability over the seed points; None when the network did not run
    max_object_prob: float | None = None

    def summary(self) -> str:
        """One log line: counts through the filters, then time per stage."""
        c = self.counts
        counts = (f"points {c.get('input', 0)}->{c.get('finite', 0)} finite->{c.get('sampled', 0)} sampled; "
                  f"grasps {c.get('decoded', 0)} decoded ({c.get('height_seeds', 0)} seeds by height)->"
                  f"{c.get('collision_free', 0)} collision-free "
                  f"(of {c.get('collision_checked', 0)} checked)->"
                  f"{c.get('after_nms', 0)} after NMS->{c.get('output', 0)} out")
        times = " ".join(f"{k} {v:.1f}" for k, v in self.timings_ms.items())
        return f"{counts}; ms: {times}"


def resolve_device(spec: str) -> torch.device:
    """'auto' -> CUDA when available, else CPU; otherwise torch.device(spec)."""
    if spec == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(spec)


def finite_points(cloud: np.ndarray) -> np.ndarray:
    """(N, 3) float32 rows whose three coordinates are finite."""
    pts = np.asarray(cloud, dtype=np.float32).reshape(-1, 3)
    return pts[finite_rows(pts)]


def sample_points(cloud: np.ndarray, voxel_size: float, num_point: int, rng: np.random.Generator) -> np.ndarray:
    """Voxel-downsample then sample exactly ``num_point`` points (float32).

    More points than needed: a random subset without replacement. Fewer: all of them
    followed by resampled duplicates (as the official demo pads), never zeros.
    """
    pts = voxel_centroids(cloud, voxel_size).astype(np.float32) if voxel_size > 0 else cloud
    return resample(pts, num_point, rng)


def resample_indices(n: int, num_point: int, rng: np.random.Generator) -> np.ndarray:
    """``num_point`` indices into n points: a subset without replacement, or all + duplicates,
    always in random order.

    The order matters: ball and cylinder queries take the first hits in index order, so a
    cloud kept in its raster order gives every neighbourhood the same one-sided sample. A
    network trained on such clouds learned that artefact and decoded nothing on clouds in
    any other order; training and inference both sample here.
    """
    if n >= num_point:
        return rng.choice(n, num_point, replace=False)
    return rng.permutation(np.concatenate([np.arange(n), rng.choice(n, num_point - n, replace=True)]))


def resample(pts: np.ndarray, num_point: int, rng: np.random.Generator) -> np.ndarray:
    """Exactly ``num_point`` rows of ``pts`` in random order (see resample_indices)."""
    return np.ascontiguousarray(pts[resample_indices(pts.shape[0], num_point, rng)], dtype=np.float32)


class GraspDetector:
    """Loads the network once; ``detect(cloud)`` runs the whole pipeline."""

    def __init__(self, config: DetectorConfig | None = None):
        self.config = config or DetectorConfig()
        cfg = self.config
        if cfg.collision_model not in COLLISION_MODELS:
            raise ValueError(f"collision_model must be one of {COLLISION_MODELS}, got {cfg.collision_model!r}")
        if cfg.num_threads:
            torch.set_num_threads(int(cfg.num_threads))
        self.device = resolve_device(cfg.device)
        torch.manual_seed(cfg.seed)  # random-weight init (tests) is reproducible too
        self.net = GraspNet()
        self.load_report: LoadReport | None = None
        path = cfg.checkpoint_path
        if path:
            self.load_report = load_checkpoint(self.net, path)
        elif not cfg.allow_random_weights:
            raise RandomWeightsRefused(
                "GraspDetector: no checkpoint_path given; refusing to run GraspNet on random weights. "
                "Pass checkpoint_path (e.g. checkpoint-rs.tar) or set allow_random_weights=True for tests.")
        self.net.to(self.device).eval()

    @property
    def uses_random_weights(self) -> bool:
        return self.load_report is None

    def detect(self, cloud_cam: np.ndarray, raw: bool = False,
               support_plane: np.ndarray | None = None) -> DetectionResult:
        """Grasps for one camera-frame cloud (N, 3) in metres.

        Args:
            cloud_cam: the (cropped) cloud in the camera optical frame.
            raw: feed the cloud unchanged when it already has ``num_point`` points and
                skip collision filter and NMS (diagnostics / comparison with the official
                network on identical input).
            support_plane: (4,) table plane [n, d] in the camera frame
                (support_plane.support_plane_in_camera); with it, seeds higher than
                ``min_object_height`` above the table are decoded too. None: objectness only.
        """
        cfg = self.config
        timings: dict[str, float] = {}
        counts: dict[str, int] = {"input": int(np.asarray(cloud_cam).reshape(-1, 3).shape[0])}
        t0 = time.perf_counter()
        pts = finite_points(cloud_cam)
        counts["finite"] = int(pts.shape[0])
        empty = DetectionResult(GraspArray.empty(), timings, counts)
        for key in ("sampled", "decoded", "height_seeds", "collision_free", "after_nms", "output"):
            counts[key] = 0
        if pts.shape[0] < MIN_POINTS:
            return empty
        rng = np.random.default_rng(cfg.seed)
        voxel = None
        if raw and pts.shape[0] == cfg.num_point:
            sampled = pts
        else:
            voxel = voxel_centroids(pts, cfg.voxel_size) if cfg.voxel_size > 0 else pts
            if voxel.shape[0] < MIN_POINTS:
                timings["prepare"] = (time.perf_counter() - t0) * 1e3
                return empty
            sampled = resample(voxel, cfg.num_point, rng)
        counts["sampled"] = int(sampled.shape[0])
        t1 = time.perf_counter()
        timings["prepare"] = (t1 - t0) * 1e3

        with torch.inference_mode():
            torch.manual_seed(cfg.seed)
            x = torch.from_numpy(np.ascontiguousarray(sampled, dtype=np.float32))[None].to(self.device)
            end_points = self.net.view_estimator({"point_clouds": x})
            # Stage 2 (crops and their MLPs) runs only for the seeds decoding keeps.
            seeds = self._object_seeds(end_points, support_plane, counts)
            end_points = self.net.grasp_generator(end_points, seeds)
            t2 = time.perf_counter()
            rows = pred_decode(end_points, seeds)[0].detach().cpu().numpy()
            max_object_prob = float(torch.softmax(end_points["objectness_score"][0].float(), 0)[1].max())
        t3 = time.perf_counter()
        timings["network"] = (t2 - t1) * 1e3
        timings["decode"] = (t3 - t2) * 1e3
        gg = GraspArray(rows)
        counts["decoded"] = len(gg)

        if cfg.run_collision and not raw and len(gg) > 0:
            # The hand filter voxelises the cloud on the same grid as the network's input
            # when the sizes match: it takes that result instead of repeating it (~30 ms).
            reuse = voxel is not None and cfg.voxel_size > 0 and cfg.hand_voxel_size == cfg.voxel_size
            gg, counts["collision_checked"] = self._best_collision_free(
                pts, gg, support_plane, voxel if reuse else None)
        t4 = time.perf_counter()
        timings["collision"] = (t4 - t3) * 1e3
        counts["collision_free"] = len(gg)

        if not raw and len(gg) > 0:
            gg = gg.nms(cfg.nms_translation_thresh, cfg.nms_rotation_thresh_deg)
        t5 = time.perf_counter()
        timings["nms"] = (t5 - t4) * 1e3
        counts["after_nms"] = len(gg)

        out = gg if raw else gg.top_k(cfg.top_k)  # raw: decode order, row for row
        timings["sort_topk"] = (time.perf_counter() - t5) * 1e3
        timings["total"] = (time.perf_counter() - t0) * 1e3
        counts["output"] = len(out)
        return DetectionResult(out, timings, counts, max_object_prob)

    def _object_seeds(self, end_points: dict, support_plane: np.ndarray | None,
                      counts: dict[str, int]) -> torch.Tensor:
        """(1, S) seeds to decode: the network's object seeds, plus the seeds above the
        support plane (without a plane or with the prior off, objectness alone).
        counts["height_seeds"]: seeds the plane added."""
        height = self.config.min_object_height
        net = torch.argmax(end_points["objectness_score"], 1) == 1            # (1, S)
        if support_plane is None or height <= 0:
            return net
        seeds = end_points["fp2_xyz"][0].detach().cpu().numpy()
        above = torch.from_numpy(heights_above(seeds, support_plane) > height)[None].to(net.device)
        counts["height_seeds"] = int((above & ~net).sum())
        return net | above

    def _best_collision_free(self, pts: np.ndarray, gg: GraspArray, support_plane: np.ndarray | None,
                             hand_voxels: np.ndarray | None = None) -> tuple[GraspArray, int]:
        """Collision-free grasps, checked best score first in chunks until top_k of them
        survive NMS; and how many were checked. Greedy NMS keeps or drops a grasp by the
        better-scored kept ones only, so the top_k equal those of checking every grasp.
        hand_voxels: pts already voxelised at hand_voxel_size, or None."""
        cfg = self.config
        collides = self._collision_test(pts, hand_voxels)
        ladder = self._table_only_test(pts, support_plane)
        ranked = gg.sorted_by_score().to_array()
        free = ranked[:0]
        for s in range(0, len(ranked), _CHECK_CHUNK):
            chunk, hit = self._shallower_if_colliding(ranked[s:s + _CHECK_CHUNK], collides, ladder)
            free = np.concatenate([free, chunk[~hit]])
            if len(GraspArray(free).nms(cfg.nms_translation_thresh, cfg.nms_rotation_thresh_deg)) >= cfg.top_k:
                return GraspArray(free), s + len(chunk)
        return GraspArray(free), len(ranked)

    def _table_only_test(self, pts: np.ndarray, support_plane: np.ndarray | None):
        """rows -> (M,) bool "the open hand meets no point above the table band", or None
        when the depth ladder is off (collision_min_depth 0, the graspnet filter, no plane)."""
        cfg = self.config
        if cfg.collision_min_depth <= 0 or cfg.collision_model != "panda" or support_plane is None:
            return None

        @functools.cache    # built on first use: most frames have no grasp colliding at its depth
        def objects() -> HandCollisionFilter | None:
            above = pts[heights_above(pts, support_plane) > TABLE_BAND_M]
            return HandCollisionFilter(above, voxel_size=cfg.hand_voxel_size) if len(above) else None

        def table_only(rows: np.ndarray) -> np.ndarray:
            hand = objects()
            return np.ones(len(rows), dtype=bool) if hand is None else ~hand.collides(rows, cfg.hand_max_points)

        return table_only

    def _shallower_if_colliding(self, rows: np.ndarray, collides, table_only) -> tuple[np.ndarray, np.ndarray]:
        """(rows, collides): a grasp whose open hand collides with the table alone is tried
        DEPTH_STEP_M shallower at a time, ending at collision_min_depth, and keeps the first
        free depth (score unchanged). On an object under 2 cm tall the predicted 1-4 cm puts
        the fingertips into the table, while the same grasp 5 mm deep is free; the executor
        screens the depth it is given the same way (its own ladder). A hand that meets an
        object is dropped: made shallower it would only hover over what it hit."""
        hit = collides(rows)
        if table_only is None or not hit.any():
            return rows, hit
        min_depth = self.config.collision_min_depth
        rows = rows.copy()
        trying = np.flatnonzero(hit & (rows[:, gr.DEPTH] > min_depth + 1e-9))
        trying = trying[table_only(rows[trying])]
        while len(trying):
            rows[trying, gr.DEPTH] = np.maximum(rows[trying, gr.DEPTH] - DEPTH_STEP_M, min_depth)
            hit[trying] = collides(rows[trying])
            trying = trying[hit[trying] & (rows[trying, gr.DEPTH] > min_depth + 1e-9)]
        return rows, hit

    def _collision_test(self, pts: np.ndarray, hand_voxels: np.ndarray | None = None):
        """rows (M, 17) -> (M,) bool collides, for the configured filter on this cloud
        (the panda filter on hand_voxels as they are when given)."""
        cfg = self.config
        if cfg.collision_model == "panda":
            hand = (HandCollisionFilter(hand_voxels, voxel_size=0.0) if hand_voxels is not None
                    else HandCollisionFilter(pts, voxel_size=cfg.hand_voxel_size))
            return lambda rows: hand.collides(rows, cfg.hand_max_points)
        det = ModelFreeCollisionDetector(pts, voxel_size=cfg.collision_voxel_size)
        return lambda rows: det.detect(rows, approach_dist=cfg.approach_dist,
                                       collision_thresh=cfg.collision_thresh)


# The weights this repository ships (models/graspnet_panda.json describes how they were made).
SHIPPED_CHECKPOINT = Path(__file__).resolve().parents[1] / "models" / "graspnet_panda.tar"


def default_checkpoint_path() -> str | None:
    """``$GRASPNET_CHECKPOINT`` when set, else the shipped weights when present."""
    p = os.environ.get("GRASPNET_CHECKPOINT")
    if p:
        return p
    return str(SHIPPED_CHECKPOINT) if SHIPPED_CHECKPOINT.is_file() else None
