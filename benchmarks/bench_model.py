"""Benchmark of the detector core on this machine: network, collision filter, NMS (medians).

Run: ``python benchmarks/bench_model.py [--repeats 5] [--threads 1,2] [--no-stages]``. Uses
random weights (timing does not depend on the values) and synthetic scenes. Prints wall
and CPU-time medians and the load average: on a shared machine the wall time follows the
load, the CPU time and the same-process ratios much less.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from graspnet_ros.collision import ModelFreeCollisionDetector, dense_collision_mask  # noqa: E402
from graspnet_ros.grasp_rows import make_rows  # noqa: E402
from graspnet_ros.grasps import GraspArray  # noqa: E402
from graspnet_ros.hand_collision import HandCollisionFilter  # noqa: E402
from graspnet_ros.model.decode import pred_decode  # noqa: E402
from graspnet_ros.model.graspnet import GraspNet  # noqa: E402
from graspnet_ros.offline_test import synthetic_cube_cloud  # noqa: E402


def median_ms(fn, repeats: int) -> tuple[float, list[float]]:
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t) * 1e3)
    return statistics.median(ts), ts


def timed(fn) -> tuple[float, float]:
    """(wall ms, CPU ms of this process) of one call. CPU time counts only the cycles this
    process got, so on a machine loaded by others it moves far less than the wall time."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return (time.perf_counter() - t) * 1e3, (time.process_time() - c) * 1e3


def load() -> str:
    return open("/proc/loadavg").read().split()[0]


def table_scene(n: int, seed: int = 0) -> np.ndarray:
    """A 0.8 x 0.6 m table with boxes and cylinders, camera-frame-like (z ~ 0.5-0.7 m)."""
    rng = np.random.default_rng(seed)
    parts = [np.stack([rng.uniform(-0.4, 0.4, n // 2), rng.uniform(-0.3, 0.3, n // 2), np.full(n // 2, 0.7)], 1)]
    per = n // 2 // 8
    for _ in range(8):
        cx, cy = rng.uniform(-0.3, 0.3, 2)
        s = rng.uniform(0.04, 0.1)
        pts = rng.uniform(-s / 2, s / 2, (per, 3))
        face = rng.integers(0, 3, per)
        pts[np.arange(per), face] = np.where(rng.random(per) < 0.5, -s / 2, s / 2)
        pts += [cx, cy, 0.7 - s / 2]
        parts.append(pts)
    return np.concatenate(parts)[:n]


def grasps_on(scene: np.ndarray, m: int, seed: int = 0) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    score, width = rng.random(m), rng.uniform(0.02, 0.1, m)
    depth = rng.choice([0.01, 0.02, 0.03, 0.04], m)
    R = Rotation.random(m, random_state=seed).as_matrix()
    rows = make_rows(score, width, depth, R, scene[rng.choice(len(scene), m)])
    return rows.astype(np.float32).astype(np.float64)  # the network's float32 grasps


_STAGES = (("fps", "furthest_point_sample"), ("ball query", "ball_query"),
           ("cylinder crop query", "cylinder_query"), ("three-nn", "three_nn"))


def _stage_timers(acc: dict):
    """Wrap the point operators, the shared MLPs and decode to sum their CPU time into acc."""
    from graspnet_ros.model import backbone, point_ops

    def wrap(owner, name, label):
        f = getattr(owner, name)

        def w(*a, **k):
            c = time.process_time()
            try:
                return f(*a, **k)
            finally:
                acc[label] = acc.get(label, 0.0) + time.process_time() - c

        setattr(owner, name, w)
        return owner, name, f

    undo = [wrap(point_ops, fn, label) for label, fn in _STAGES]
    undo.append(wrap(backbone.SharedMLP, "forward_grouped_max", "SA MLPs"))
    undo.append(wrap(backbone.SharedMLP, "forward_rows", "FP + crop MLPs"))
    return undo


def bench_network(repeats: int, threads: list[int], stages: bool) -> None:
    torch.manual_seed(0)
    net = GraspNet().eval()
    cloud = synthetic_cube_cloud(0)
    rng = np.random.default_rng(0)
    x = torch.from_numpy(cloud[rng.choice(len(cloud), 20000, replace=False)])[None]
    run = lambda: pred_decode(net({"point_clouds": x}))  # noqa: E731
    with torch.inference_mode():
        for nt in threads:
            torch.set_num_threads(nt)
            run()  # warm-up
            la = load()
            w, c = zip(*(timed(run) for _ in range(repeats)))
            print(f"forward + decode, 20000 points, {nt} thread(s): median wall {statistics.median(w):.0f} ms, "
                  f"median CPU {statistics.median(c):.0f} ms  (wall runs: {', '.join(f'{t:.0f}' for t in w)}; "
                  f"load {la} -> {load()})")
        if stages:
            torch.set_num_threads(threads[0])
            acc: dict = {}
            undo = _stage_timers(acc)
            try:
                n = max(2, repeats // 2)
                for _ in range(n):
                    c0 = time.process_time()
                    ep = net({"point_clouds": x})
                    c1 = time.process_time()
                    pred_decode(ep)
                    acc["decode"] = acc.get("decode", 0.0) + time.process_time() - c1
                    acc["total forward"] = acc.get("total forward", 0.0) + c1 - c0
            finally:
                for owner, name, f in undo:
                    setattr(owner, name, f)
            rest = acc["total forward"] - sum(v for k, v in acc.items() if k not in ("total forward", "decode"))
            acc["other (gathers, dedup, heads)"] = rest
            print(f"  stages, CPU ms per forward ({threads[0]} thread(s), {n} runs): "
                  + ", ".join(f"{k} {v / n * 1e3:.0f}" for k, v in acc.items()))


def bench_collision(repeats: int) -> None:
    scene = table_scene(50000)
    det = ModelFreeCollisionDetector(scene, voxel_size=0.01)
    a = grasps_on(det.scene_points, 1024)
    vox = [timed(lambda: ModelFreeCollisionDetector(scene, voxel_size=0.01))[0] for _ in range(repeats)]
    n = det.scene_points.shape[0]
    det.detect(a)
    tracemalloc.start()
    mask = det.detect(a)
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    tracemalloc.start()
    dmask = dense_collision_mask(det.scene_points, a)
    dpeak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    # interleaved: each round times ours (median of 5) and the dense formulation once, so
    # both see the same load; the ratio of each round is the robust figure
    la = load()
    ours_w, ours_c, dense_w, dense_c, ratio_w, ratio_c = [], [], [], [], [], []
    for _ in range(repeats):
        w, c = zip(*(timed(lambda: det.detect(a)) for _ in range(5)))
        dw, dc = timed(lambda: dense_collision_mask(det.scene_points, a))
        ours_w.append(statistics.median(w))
        ours_c.append(statistics.median(c))
        dense_w.append(dw)
        dense_c.append(dc)
        ratio_w.append(dw / ours_w[-1])
        ratio_c.append(dc / ours_c[-1])
    med = statistics.median
    print(f"collision filter, 1024 grasps vs 50000-point cloud ({n} voxels at 0.01 m): median wall "
          f"{med(ours_w):.1f} ms, CPU {med(ours_c):.1f} ms (+ {med(vox):.1f} ms voxelisation), "
          f"peak extra memory {peak:.1f} MiB, {int(mask.sum())} collide")
    print(f"dense formulation (vectorised numpy, one (M,N,3) float64 array as the official code) on the same "
          f"1024 grasps: median wall {med(dense_w):.0f} ms, CPU {med(dense_c):.0f} ms, peak {dpeak:.0f} MiB; "
          f"same masks: {np.array_equal(mask, dmask)}; speed-up, median of {repeats} interleaved rounds: "
          f"x{med(ratio_w):.1f} wall, x{med(ratio_c):.1f} CPU (load {la} -> {load()})")


def bench_hand_filter(repeats: int) -> None:
    """The detector's default filter (open Panda hand, 5 mm voxels) against the baseline's,
    each including its voxelisation, timed in alternation on the same cloud and grasps: 100
    grasps is a typical decoded count on the validation views, 1024 (every seed) the worst."""
    scene = table_scene(50000)
    med = statistics.median
    for m in (100, 1024):
        a = grasps_on(scene, m)
        hand_w, base_w = [], []
        for _ in range(repeats):
            hand_w.append(timed(lambda: HandCollisionFilter(scene).collides(a))[0])
            base_w.append(timed(lambda: ModelFreeCollisionDetector(scene, voxel_size=0.01).detect(a))[0])
        hand = HandCollisionFilter(scene)
        print(f"hand filter (open Panda hand), {m} grasps vs 50000-point cloud ({len(hand.points)} "
              f"voxels at 0.005 m): median wall {med(hand_w):.1f} ms with voxelisation, "
              f"{int(hand.collides(a).sum())} collide; baseline filter {med(base_w):.1f} ms; "
              f"ratio x{med(h / b for h, b in zip(hand_w, base_w)):.1f}")


def bench_nms(repeats: int) -> None:
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    m = 1024
    score = rng.random(m)
    base = Rotation.random(8, random_state=2)
    R = (Rotation.from_rotvec(rng.normal(0, 0.3, (m, 3))) * base[rng.integers(0, 8, m)]).as_matrix()
    a = make_rows(score, 0.0, 0.0, R, rng.uniform(-0.1, 0.1, (m, 3)))
    g = GraspArray(a)
    med, _ = median_ms(lambda: g.nms(), repeats * 4)
    ours = g.nms().to_array()
    line = f"NMS, 1024 grasps: ours median {med:.2f} ms, kept {len(ours)}"
    try:
        from grasp_nms import nms_grasp
    except ImportError:
        print(line + "; grasp_nms not installed")
        return
    rmed, _ = median_ms(lambda: nms_grasp(a, 0.03, 30.0 / 180.0 * math.pi), repeats * 4)
    ref = nms_grasp(a, 0.03, 30.0 / 180.0 * math.pi)
    print(line + f"; grasp_nms.nms_grasp median {rmed:.2f} ms, kept {len(ref)}; identical: {np.array_equal(ours, ref)}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", default="1,2", help="torch thread counts for the network, comma-separated")
    ap.add_argument("--no-stages", action="store_true", help="skip the per-stage CPU profile of the network")
    args = ap.parse_args()
    threads = [int(t) for t in args.threads.split(",")]
    print(f"torch {torch.__version__}, {os.cpu_count()} CPUs, load average {load()}")
    bench_nms(args.repeats)
    bench_collision(args.repeats)
    bench_hand_filter(args.repeats)
    bench_network(args.repeats, threads, not args.no_stages)
    print(f"max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
