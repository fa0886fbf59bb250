"""Benchmark of one training step (forward, loss, backward, Adam) on real scenes (medians).

Run: ``python benchmarks/bench_train_step.py [--data data/recipe] [--steps 6] [--threads 2]``.
``--phases`` instead times the phases of the shipped step (backbone and stage 1, label
matching, stage 2, loss, backward, Adam) and the whole step at smaller inputs (input points,
stage-2 seeds per cloud), each phase's median in CPU and wall ms.
Needs a dataset from ``scripts/make_dataset.py``. Times the shipped code, then a baseline in
the same process (``--baseline``): ``numpy-loops``, the point operators' numpy loops instead
of their compiled ones (``point_ops.numpy_loops``); ``amax``, the set-abstraction max taken
with ``amax`` (the straightforward form), whose backward builds an equality mask over every
row; or ``concatenated``, each set abstraction's first layer on the concatenated [xyz;
features] rows (``backbone.concatenated_first_layers``). Both start from the same weights
and see the same batches, one step of each in turn; the first step is a warm-up and not
counted.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_model import load, timed  # noqa: E402

from graspnet_ros.model import backbone, point_ops  # noqa: E402
from graspnet_ros.model.graspnet import GraspNet  # noqa: E402
from graspnet_train.dataset import GraspViewDataset, collate, scene_files  # noqa: E402
from graspnet_train.loss import get_loss, train_forward  # noqa: E402


@contextmanager
def amax_pooling():
    """The baseline: training-mode group max by ``amax`` (same values, costlier backward)."""
    shipped = backbone.SharedMLP.__dict__["train_group_max"]      # the staticmethod itself
    backbone.SharedMLP.train_group_max = staticmethod(
        lambda h, group: h.reshape(h.shape[0] // group, group, -1).amax(dim=1))
    try:
        yield
    finally:
        backbone.SharedMLP.train_group_max = shipped


BASELINES = {"numpy-loops": point_ops.numpy_loops, "amax": amax_pooling,
             "concatenated": backbone.concatenated_first_layers}


def trainer(batch: dict, seed: int):
    """A step function on fresh seeded weights, warmed up on batch."""
    torch.manual_seed(seed)
    net = GraspNet().train()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    gen = torch.Generator()

    def step(b):
        gen.manual_seed(seed)
        loss, _ = get_loss(train_forward(net, b, "cpu", max_stage2_seeds=256, generator=gen))
        opt.zero_grad()
        loss.backward()
        opt.step()

    step(batch)
    return step


def interleaved_times(batches: list[dict], seed: int, baseline_code) -> tuple[list[float], list[float]]:
    """Wall ms per step of the shipped code and of the baseline (run inside the context
    manager baseline_code()), alternating step by step so that a change in the machine's
    load falls on both alike."""
    shipped_step = trainer(batches[0], seed)
    with baseline_code():
        baseline_step = trainer(batches[0], seed)
    shipped, baseline = [], []
    for b in batches[1:]:
        shipped.append(timed(lambda: shipped_step(b))[0])
        with baseline_code():
            baseline.append(timed(lambda: baseline_step(b))[0])
    return shipped, baseline


def timed_phases(net, opt, batch: dict, num_point: int, stage2_seeds: int,
                 gen: torch.Generator) -> dict[str, float]:
    """Wall ms of each phase of one training step on `batch` cut to num_point points."""
    from graspnet_train.loss import (
        _gather_seeds,
        match_grasp_view_and_label,
        process_grasp_labels,
        select_stage2_seeds,
    )

    b = dict(batch, point_clouds=batch["point_clouds"][:, :num_point],
             objectness_label=batch["objectness_label"][:, :num_point])
    t = {}
    clock = time.perf_counter()

    def lap(name):
        nonlocal clock
        now = time.perf_counter()
        t[name] = (now - clock) * 1e3
        clock = now

    ep = net.view_estimator({"point_clouds": b["point_clouds"]})
    lap("backbone + stage 1")
    ep["objectness_label"] = b["objectness_label"]
    ep = match_grasp_view_and_label(process_grasp_labels(ep, b, 0.015), b)
    inds, valid = select_stage2_seeds(ep, stage2_seeds, gen)
    ep["stage2_inds"], ep["stage2_valid"] = inds, valid
    for k in ("batch_grasp_label", "batch_grasp_width", "batch_grasp_tolerance", "batch_grasp_point"):
        ep[k] = _gather_seeds(ep[k], inds)
    lap("label matching")
    g = net.grasp_generator
    feats = g.crop(ep["batch_grasp_point"], ep["input_xyz"],
                   _gather_seeds(ep["grasp_top_view_rot"].detach(), inds))
    ep = g.tolerance(feats, g.operation(feats, ep))
    lap("stage 2")
    loss, _ = get_loss(ep)
    lap("loss")
    opt.zero_grad()
    loss.backward()
    lap("backward")
    opt.step()
    lap("adam")
    t["step"] = sum(t.values())
    return t


def print_phases(batches: list[dict], variants: list[tuple[int, int]]) -> None:
    """Median ms per phase for each (input points, stage-2 seeds) variant, interleaved."""
    torch.manual_seed(0)
    net = GraspNet().train()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(0)
    timed_phases(net, opt, batches[0], *variants[0], gen)       # warm-up
    runs: dict[tuple[int, int], list[dict]] = {v: [] for v in variants}
    for b in batches[1:]:
        for v in variants:
            runs[v].append(timed_phases(net, opt, b, *v, gen))
    base = statistics.median(r["step"] for r in runs[variants[0]])
    for (n, k), rs in runs.items():
        med = {name: statistics.median(r[name] for r in rs) for name in rs[0]}
        parts = ", ".join(f"{name} {ms:.0f}" for name, ms in med.items() if name != "step")
        print(f"  {n} points, {k} stage-2 seeds: step {med['step']:.0f} ms "
              f"({med['step'] / base:.2f} of the first) = {parts}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="data/recipe", help="dataset directory (train split)")
    ap.add_argument("--steps", type=int, default=6, help="timed steps per variant")
    ap.add_argument("--batch-size", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--baseline", choices=list(BASELINES), default="numpy-loops",
                    help="what the shipped step is timed against")
    ap.add_argument("--phases", action="store_true",
                    help="time the phases of a step at 20000/10000 points, 256/128 stage-2 seeds")
    args = ap.parse_args(argv)
    files = scene_files(args.data, "train")
    if not files:
        print(f"no training scenes in {args.data}: make them with scripts/make_dataset.py", file=sys.stderr)
        return 2
    torch.set_num_threads(args.threads)
    views = GraspViewDataset(files, 20000, seed=0)
    bs = args.batch_size
    batches = [collate([views[(i * bs + j) % len(views)] for j in range(bs)]) for i in range(args.steps + 1)]
    la = load()
    if args.phases:
        print(f"training step phases, batch {bs}, {args.threads} thread(s), {args.steps} steps each, "
              f"wall ms medians (load {la}):")
        print_phases(batches, [(20000, 256), (10000, 256), (20000, 128), (10000, 128)])
        print(f"(load {load()})")
        return 0
    shipped, baseline = interleaved_times(batches, 0, BASELINES[args.baseline])
    ms, mb = statistics.median(shipped), statistics.median(baseline)
    print(f"training step, batch {bs}, 20000 points, {args.threads} thread(s), {args.steps} steps each "
          f"(load {la} -> {load()}):")
    print(f"  shipped:  median {ms:.0f} ms  ({', '.join(f'{t:.0f}' for t in shipped)})")
    print(f"  baseline ({args.baseline}): median {mb:.0f} ms  ({', '.join(f'{t:.0f}' for t in baseline)})")
    print(f"  shipped / baseline: {ms / mb:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
