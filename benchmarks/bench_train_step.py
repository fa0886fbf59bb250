"""Benchmark of one training step (forward, loss, backward, Adam) on real scenes (medians).

Run: ``python benchmarks/bench_train_step.py [--data data/recipe] [--steps 6] [--threads 2]``.
Needs a dataset from ``scripts/make_dataset.py``. Times the shipped code, then a baseline in
the same process: the set-abstraction max taken with ``amax`` (the straightforward form), whose
backward builds an equality mask over every row. Both start from the same weights and
see the same batches, one step of each in turn; the first step is a warm-up and not counted.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from contextlib import contextmanager
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_model import load, timed  # noqa: E402

from graspnet_ros.model import backbone  # noqa: E402
from graspnet_ros.model.graspnet import GraspNet  # noqa: E402
from graspnet_train.dataset import GraspViewDataset, collate, scene_files  # noqa: E402
from graspnet_train.loss import get_loss, train_forward  # noqa: E402


@contextmanager
def amax_pooling():
    """The baseline: training-mode group max by ``amax`` (same values, costlier backward)."""
    shipped = backbone.SharedMLP.forward_grouped_max

    def grouped_amax(self, x, group):
        if not self.training:
            return shipped(self, x, group)
        h = x
        for layer in self.layers():
            h = layer.forward_rows(h)
        return h.reshape(x.shape[0] // group, group, -1).amax(dim=1)

    backbone.SharedMLP.forward_grouped_max = grouped_amax
    try:
        yield
    finally:
        backbone.SharedMLP.forward_grouped_max = shipped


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


def interleaved_times(batches: list[dict], seed: int) -> tuple[list[float], list[float]]:
    """Wall ms per step of the shipped code and of the baseline, alternating step by step so
    that a change in the machine's load falls on both alike."""
    shipped_step = trainer(batches[0], seed)
    with amax_pooling():
        baseline_step = trainer(batches[0], seed)
    shipped, baseline = [], []
    for b in batches[1:]:
        shipped.append(timed(lambda: shipped_step(b))[0])
        with amax_pooling():
            baseline.append(timed(lambda: baseline_step(b))[0])
    return shipped, baseline


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="data/recipe", help="dataset directory (train split)")
    ap.add_argument("--steps", type=int, default=6, help="timed steps per variant")
    ap.add_argument("--batch-size", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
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
    shipped, baseline = interleaved_times(batches, seed=0)
    ms, mb = statistics.median(shipped), statistics.median(baseline)
    print(f"training step, batch {bs}, 20000 points, {args.threads} thread(s), {args.steps} steps each "
          f"(load {la} -> {load()}):")
    print(f"  shipped (max):   median {ms:.0f} ms  ({', '.join(f'{t:.0f}' for t in shipped)})")
    print(f"  baseline (amax): median {mb:.0f} ms  ({', '.join(f'{t:.0f}' for t in baseline)})")
    print(f"  shipped / baseline: {ms / mb:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
