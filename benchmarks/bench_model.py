"""Benchmark of the detector core on this machine: network, collision filter, NMS (medians).

Run: ``python benchmarks/bench_model.py [--repeats 5] [--threads 1,2] [--no-stages]
[--network-only] [--compile-mlps]``. The network runs the shipped weights on a synthetic cube cloud (their
objectness sets how many seeds the detector path sends through stage 2), alternating the
official path (with the point operators' numpy loops) and the detector's (with their
compiled loops, ``graspnet_ros.model.compiled_loops``) in one process, and prints a per-operator CPU profile with
each MLP's achieved GFLOP/s. Collision filter and NMS use synthetic scenes. Prints wall and
CPU-time medians and the load average: on a shared machine the wall time follows the load,
the CPU time and the same-process ratios much less. ``--compile-mlps`` also times the
detector path with its MLP kernels (``SharedMLP.forward_rows``, ``forward_grouped_max``)
through ``torch.compile`` (inductor, dynamic shapes), alternated with the eager kernels.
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
from graspnet_ros.grasp_detector import SHIPPED_CHECKPOINT  # noqa: E402
from graspnet_ros.grasp_rows import make_rows  # noqa: E402
from graspnet_ros.grasps import GraspArray  # noqa: E402
from graspnet_ros.hand_collision import HandCollisionFilter  # noqa: E402
from graspnet_ros.model import backbone, point_ops  # noqa: E402
from graspnet_ros.model.checkpoint import load_checkpoint  # noqa: E402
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
# FP32 peak of one core of this CPU: two 8-wide FMA units, 2 flops each, per cycle.
FLOPS_PER_CYCLE = 32


def _cpu_hz() -> float | None:
    for line in open("/proc/cpuinfo"):
        if line.startswith("cpu MHz"):
            return float(line.split(":")[1]) * 1e6
    return None


def _wrap(owner, name: str, account):
    """Replace owner.name by a wrapper that passes (args, result, CPU seconds) to account."""
    f = getattr(owner, name)

    def w(*a, **k):
        c = time.process_time()
        out = f(*a, **k)
        account(a, out, time.process_time() - c)
        return out

    setattr(owner, name, w)
    return owner, name, f


def _stage_timers(net, acc: dict, macs: dict):
    """Wrap the point operators and each shared MLP (by module name) to sum their CPU time
    into acc and the MLPs' multiply-accumulates into macs."""

    def adder(label):
        return lambda a, out, dt: acc.__setitem__(label, acc.get(label, 0.0) + dt)

    undo = [_wrap(point_ops, fn, adder(label)) for label, fn in _STAGES]
    for name, mod in net.named_modules():
        if isinstance(mod, backbone.SharedMLP):
            label = f"MLP {name.split('.')[-2]}"        # sa1..sa4, fp1, fp2, crop
            per_row = sum(layer.conv.in_channels * layer.conv.out_channels for layer in mod.layers())

            def account(a, out, dt, label=label, per_row=per_row):
                acc[label] = acc.get(label, 0.0) + dt
                macs[label] = macs.get(label, 0) + a[0].shape[0] * per_row

            first = mod.layers()[0].conv
            feature_half = (first.in_channels - 3) * first.out_channels

            def account_split(a, out, dt, label=label, per_row=per_row, half=feature_half):
                rel_xyz, features = a[0], a[1]     # the feature half runs once per source row
                acc[label] = acc.get(label, 0.0) + dt
                macs[label] = (macs.get(label, 0) + rel_xyz.numel() // 3 * (per_row - half)
                               + features.numel() // features.shape[-1] * half)

            for method in ("forward_rows", "forward_grouped_max"):
                undo.append(_wrap(mod, method, account))
            undo.append(_wrap(mod, "forward_grouped_max_split", account_split))
    return undo


def _undo(undo) -> None:
    for owner, name, f in reversed(undo):
        if isinstance(owner, torch.nn.Module):
            delattr(owner, name)       # the instance attribute shadowed the class method
        else:
            setattr(owner, name, f)


def reference_path(net, x):
    """The official network: both stages on every seed, then decode, with the point
    operators' numpy loops (point_ops.numpy_loops) instead of the compiled ones and each set
    abstraction's first layer on the concatenated rows (backbone.concatenated_first_layers)."""
    with point_ops.numpy_loops(), backbone.concatenated_first_layers():
        return pred_decode(net({"point_clouds": x}))[0]


def detector_path(net, x):
    """GraspDetector's: stage 2 only for the seeds decoding keeps (objectness here)."""
    ep = net.view_estimator({"point_clouds": x})
    seeds = ep["objectness_score"].argmax(1) == 1
    return pred_decode(net.grasp_generator(ep, seeds), seeds)[0]


def bench_network(repeats: int, threads: list[int], stages: bool, checkpoint: str | None) -> None:
    torch.manual_seed(0)
    net = GraspNet().eval()
    if checkpoint:
        load_checkpoint(net, checkpoint)
    cloud = synthetic_cube_cloud(0)
    rng = np.random.default_rng(0)
    x = torch.from_numpy(cloud[rng.choice(len(cloud), 20000, replace=False)])[None]
    weights = checkpoint or "random weights"
    with torch.inference_mode():
        ref, fast = reference_path(net, x), detector_path(net, x)
        same = ref.shape == fast.shape and bool(torch.allclose(ref, fast, rtol=1e-4, atol=1e-5))
        seeds = int((net.view_estimator({"point_clouds": x})["objectness_score"].argmax(1) == 1).sum())
        print(f"network on 20000 points of the synthetic cube cloud ({weights}): {seeds} of 1024 seeds "
              f"decoded; detector path's grasps equal the reference's within 1e-4: {same} ({len(ref)} grasps)")
        for nt in threads:
            torch.set_num_threads(nt)
            reference_path(net, x), detector_path(net, x)  # warm-up
            la = load()
            rw, rc, fw, fc, ratio = [], [], [], [], []
            for _ in range(repeats):        # alternated, so both paths see the same load
                w, c = timed(lambda: reference_path(net, x))
                w2, c2 = timed(lambda: detector_path(net, x))
                rw.append(w), rc.append(c), fw.append(w2), fc.append(c2), ratio.append(w / w2)
            med = statistics.median
            print(f"forward + decode, 20000 points, {nt} thread(s): reference median wall {med(rw):.0f} ms "
                  f"(CPU {med(rc):.0f}), detector path {med(fw):.0f} ms (CPU {med(fc):.0f}); "
                  f"speed-up x{med(ratio):.2f} (median of {repeats} alternated pairs; load {la} -> {load()})")
        if stages:
            _print_stages(net, x, threads[0], max(2, repeats // 2))


def _print_stages(net, x, nt: int, n: int) -> None:
    torch.set_num_threads(nt)
    hz = _cpu_hz()
    for label, path in (("reference", reference_path), ("detector path", detector_path)):
        acc: dict = {}
        macs: dict = {}
        undo = _stage_timers(net, acc, macs)
        try:
            total = sum(timed(lambda: path(net, x))[1] for _ in range(n)) / 1e3
        finally:
            _undo(undo)
        acc["other (gathers, dedup, heads, decode)"] = total - sum(acc.values())
        print(f"  {label}, CPU ms per forward + decode ({nt} thread(s), {n} runs, total {total / n * 1e3:.0f}):")
        for k, v in acc.items():
            line = f"    {k:40s} {v / n * 1e3:7.1f} ms"
            if k in macs and v > 0:
                gflops = 2 * macs[k] / v / 1e9
                peak = f" of a {FLOPS_PER_CYCLE * hz / 1e9:.0f} GFLOP/s core peak" if hz else ""
                line += f"  {macs[k] / n / 1e9:5.2f} GMAC, {gflops:5.1f} GFLOP/s{peak}"
            print(line)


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


def bench_compiled_mlps(repeats: int, threads: list[int], checkpoint: str | None) -> None:
    """The detector path with torch.compile'd MLP kernels against the eager ones: the
    point operations are numpy, so only the torch code between them can compile."""
    net = GraspNet().eval()
    if checkpoint:
        load_checkpoint(net, checkpoint)
    cloud = synthetic_cube_cloud(0)
    x = torch.from_numpy(cloud[np.random.default_rng(0).choice(len(cloud), 20000, replace=False)])[None]
    mlp = backbone.SharedMLP
    eager = {"forward_rows": mlp.forward_rows, "forward_grouped_max": mlp.forward_grouped_max}
    compiled = {k: torch.compile(f, dynamic=True) for k, f in eager.items()}

    def use(kernels: dict) -> None:
        for k, f in kernels.items():
            setattr(mlp, k, f)
    try:
        with torch.inference_mode():
            ref = detector_path(net, x)
            use(compiled)
            t = time.perf_counter()
            out = detector_path(net, x)
            same = ref.shape == out.shape and bool(torch.allclose(ref, out, rtol=1e-4, atol=1e-5))
            print(f"torch.compile of the MLP kernels: first call {time.perf_counter() - t:.0f} s "
                  f"(compilation); grasps equal within 1e-4: {same}")
            for nt in threads:
                torch.set_num_threads(nt)
                detector_path(net, x)     # warm-up (a recompilation for this thread count)
                ratio, ew, cw = [], [], []
                for _ in range(repeats):
                    use(eager)
                    w = timed(lambda: detector_path(net, x))[0]
                    use(compiled)
                    w2 = timed(lambda: detector_path(net, x))[0]
                    ew.append(w), cw.append(w2), ratio.append(w / w2)
                med = statistics.median
                print(f"  {nt} thread(s): eager median {med(ew):.0f} ms, compiled {med(cw):.0f} ms, "
                      f"speed-up x{med(ratio):.2f} (median of {repeats} alternated pairs)")
    finally:
        use(eager)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", default="1,2", help="torch thread counts for the network, comma-separated")
    ap.add_argument("--no-stages", action="store_true", help="skip the per-stage CPU profile of the network")
    ap.add_argument("--checkpoint", default=str(SHIPPED_CHECKPOINT) if SHIPPED_CHECKPOINT.is_file() else None,
                    help="weights for the network timing (default: the shipped ones; their objectness "
                         "decides how many seeds the detector path sends through stage 2)")
    ap.add_argument("--network-only", action="store_true", help="time the network alone")
    ap.add_argument("--compile-mlps", action="store_true",
                    help="also time the detector path with torch.compile'd MLP kernels (minutes to compile)")
    args = ap.parse_args()
    threads = [int(t) for t in args.threads.split(",")]
    print(f"torch {torch.__version__}, {os.cpu_count()} CPUs, load average {load()}")
    if not args.network_only:
        bench_nms(args.repeats)
        bench_collision(args.repeats)
        bench_hand_filter(args.repeats)
    bench_network(args.repeats, threads, not args.no_stages, args.checkpoint)
    if args.compile_mlps:
        bench_compiled_mlps(args.repeats, threads, args.checkpoint)
    print(f"max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
