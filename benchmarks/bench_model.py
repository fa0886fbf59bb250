"""Benchmark of the detector core on this machine: network, collision filter, NMS (medians).

Run: ``python benchmarks/bench_model.py [--repeats 5] [--threads 2]``. Uses random
weights (timing does not depend on the values) and synthetic scenes.
"""

from __future__ import annotations

import argparse
import math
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
from graspnet_ros.grasps import GraspArray  # noqa: E402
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


def table_scene(n: int, seed: int = 0) -> np.ndarray:
    """A 0.8 x 0.6 m table with boxes and cylinders, camera-frame-like (z ~ 0.5-0.7 m)."""
    rng = np.random.default_rng(seed)
    parts = [np.stack([rng.uniform(-0.4, 0.4, n // 2), rng.uniform(-0.3, 0.3, n // 2), np.full(n // 2, 0.7)], 1)]
    per = n // 2 // 8
    for k in range(8):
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
    a = np.zeros((m, 17), np.float32)
    a[:, 0] = rng.random(m)
    a[:, 1] = rng.uniform(0.02, 0.1, m)
    a[:, 2] = 0.02
    a[:, 3] = rng.choice([0.01, 0.02, 0.03, 0.04], m)
    a[:, 4:13] = Rotation.random(m, random_state=seed).as_matrix().reshape(m, 9)
    a[:, 13:16] = scene[rng.choice(len(scene), m)]
    a[:, 16] = -1
    return a.astype(np.float64)


def bench_network(repeats: int) -> None:
    torch.manual_seed(0)
    net = GraspNet().eval()
    cloud = synthetic_cube_cloud(0)
    rng = np.random.default_rng(0)
    x = torch.from_numpy(cloud[rng.choice(len(cloud), 20000, replace=False)])[None]
    with torch.inference_mode():
        pred_decode(net({"point_clouds": x}))  # warm-up
        med, ts = median_ms(lambda: pred_decode(net({"point_clouds": x})), repeats)
    print(f"forward + decode, 20000 points: median {med:.0f} ms  (runs: {', '.join(f'{t:.0f}' for t in ts)})")


def bench_collision(repeats: int) -> None:
    scene = table_scene(50000)
    det = ModelFreeCollisionDetector(scene, voxel_size=0.01)
    a = grasps_on(det.scene_points, 1024)
    t0 = time.perf_counter()
    ModelFreeCollisionDetector(scene, voxel_size=0.01)
    voxel_ms = (time.perf_counter() - t0) * 1e3
    det.detect(a)
    med, _ = median_ms(lambda: det.detect(a), repeats)
    tracemalloc.start()
    mask = det.detect(a)
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    n = det.scene_points.shape[0]
    print(f"collision filter, 1024 grasps vs 50000-point cloud ({n} voxels at 0.01 m): median {med:.1f} ms "
          f"(+ {voxel_ms:.1f} ms voxelisation), peak extra memory {peak:.1f} MiB, {int(mask.sum())} collide")
    # dense formulation: (M, N, 3) float64 per chunk; run on a subset and scale
    sub = 128
    dense_bytes = 1024 * n * 3 * 8
    tracemalloc.start()
    dmed, _ = median_ms(lambda: dense_collision_mask(det.scene_points, a[:sub]), max(1, repeats // 2))
    dpeak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    same = np.array_equal(dense_collision_mask(det.scene_points, a[:sub]), mask[:sub])
    scaled = dmed * 1024 / sub
    print(f"dense formulation on {sub} grasps: median {dmed:.1f} ms, peak {dpeak:.0f} MiB -> scaled to 1024: "
          f"{scaled:.0f} ms, {dense_bytes / 2**20 * 6:.0f} MiB or more (one (M,N,3) float64 array is "
          f"{dense_bytes / 2**20:.0f} MiB); same masks on the subset: {same}; speed-up x{scaled / med:.1f}")


def bench_nms(repeats: int) -> None:
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    m = 1024
    a = np.zeros((m, 17))
    a[:, 0] = rng.random(m)
    a[:, 2] = 0.02
    base = Rotation.random(8, random_state=2)
    a[:, 4:13] = (Rotation.from_rotvec(rng.normal(0, 0.3, (m, 3))) * base[rng.integers(0, 8, m)]).as_matrix().reshape(m, 9)
    a[:, 13:16] = rng.uniform(-0.1, 0.1, (m, 3))
    a[:, 16] = -1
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
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, load average "
          f"{open('/proc/loadavg').read().split()[0]}")
    bench_nms(args.repeats)
    bench_collision(args.repeats)
    bench_network(args.repeats)
    print(f"max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
