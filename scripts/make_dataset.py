#!/usr/bin/env python3
"""Generate synthetic GraspNet-style training scenes (graspnet_train.scenes).

  python scripts/make_dataset.py --out data/grasp_v1 --scenes 40 --workers 2
  python scripts/make_dataset.py --out data/grasp_v1 --scenes 8 --split val
  python scripts/make_dataset.py --out data/grasp_v1 --scenes 60 --start-seed 10000 \
      --min-objects 1 --max-objects 2 --family-weight mesh=3     # sparse: flat objects alone

Seeded (scene i of a split has seed start_seed + i; the seed alone fixes the scene),
resumable (finished scene files are skipped; files are written atomically), parallel
(--workers processes), with a progress bar; prints the dataset size and generation speed.
Held-out meshes (random_urdfs 800-999) appear only with --split unseen (evaluation only).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

DEFAULT_START = {"train": 0, "val": 100_000, "unseen": 200_000}


def _work(args):
    """One scene -> (seed, grasp points, views, seconds, timings, why it was skipped or None)."""
    seed, out, cfg_kw = args
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from graspnet_train.scenes import EmptySceneError, SceneConfig, generate_scene, save_scene, scene_path

    t = time.perf_counter()
    try:
        data = generate_scene(seed, SceneConfig(**cfg_kw))
    except EmptySceneError as e:
        return seed, 0, 0, time.perf_counter() - t, {}, str(e)
    save_scene(data, scene_path(out, seed))
    return seed, len(data.labels.points), len(data.views), time.perf_counter() - t, data.timings, None


def parse_family_weights(items: list[str]) -> dict[str, float]:
    """['mesh=3', 'box=0.5'] -> {'mesh': 3.0, 'box': 0.5}."""
    out = {}
    for item in items:
        name, _, w = item.partition("=")
        try:
            out[name.strip()] = float(w)
        except ValueError:
            raise SystemExit(f"--family-weight expects NAME=WEIGHT (e.g. mesh=3), got '{item}'") from None
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="dataset directory (scene_NNNNNN.npz files)")
    ap.add_argument("--scenes", type=int, required=True, help="number of scenes of this split")
    ap.add_argument("--split", default="train", choices=["train", "val", "unseen"])
    ap.add_argument("--start-seed", type=int, default=None,
                    help="first scene seed (default: train 0, val 100000, unseen 200000)")
    ap.add_argument("--workers", type=int, default=1, help="worker processes")
    ap.add_argument("--views", type=int, default=8, help="camera views per scene")
    ap.add_argument("--min-objects", type=int, default=1)
    ap.add_argument("--max-objects", type=int, default=8)
    ap.add_argument("--family-weight", action="append", default=[], metavar="NAME=W",
                    help="multiply a family's draw weight (worlds/families.yaml), e.g. mesh=3; repeatable")
    ap.add_argument("--family-list", action="append", default=None, metavar="NAME",
                    help="draw objects from worlds/NAME.yaml (repeatable; default: families), "
                         "e.g. --family-list families --family-list flat_families")
    ap.add_argument("--grasp-spacing", type=float, default=0.012, help="grasp point spacing [m]")
    args = ap.parse_args(argv)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = DEFAULT_START[args.split] if args.start_seed is None else args.start_seed
    seeds = [start + i for i in range(args.scenes)]
    from graspnet_train.scenes import SceneConfig, check_same_config, scene_families, scene_path

    cfg_kw = dict(split=args.split, num_views=args.views, min_objects=args.min_objects,
                  max_objects=args.max_objects, grasp_spacing=args.grasp_spacing,
                  family_weights=parse_family_weights(args.family_weight),
                  family_lists=tuple(args.family_list or ("families",)))
    try:                                           # bad arguments fail here, not in a worker
        cfg = SceneConfig(**cfg_kw)
        scene_families(cfg)
        todo = []
        for s in seeds:
            if scene_path(out, s).exists():
                check_same_config(scene_path(out, s), cfg)
            else:
                todo.append(s)
    except ValueError as e:
        raise SystemExit(f"make_dataset: {e}") from None
    print(f"{args.split}: {len(seeds)} scenes (seeds {seeds[0]}..{seeds[-1]}), "
          f"{len(seeds) - len(todo)} already done, {len(todo)} to generate with {args.workers} worker(s)")
    from tqdm import tqdm

    t0 = time.perf_counter()
    n_points = n_views = 0
    label_s = 0.0
    skipped = {}
    log = open(out / "generation_log.jsonl", "a")
    jobs = [(s, str(out), cfg_kw) for s in todo]
    if todo:
        pool = mp.get_context("spawn").Pool(args.workers) if args.workers > 1 else None
        it = pool.imap_unordered(_work, jobs) if pool else map(_work, jobs)
        bar = tqdm(it, total=len(jobs), unit="scene", dynamic_ncols=True)
        try:
            for seed, npts, nv, dt, timings, why in bar:
                if why:
                    skipped[seed] = why
                n_points += npts
                n_views += nv
                label_s += timings.get("label_s", 0.0)
                el = time.perf_counter() - t0
                bar.set_postfix(points=n_points, labels_per_s=f"{n_points * 14400 / el:.0f}")
                log.write(json.dumps(dict(timings, seed=seed, grasp_points=npts, views=nv, seconds=dt,
                                          skipped=why)) + "\n")
                log.flush()
        finally:
            if pool:
                pool.close()
                pool.join()
    el = time.perf_counter() - t0
    files = sorted(out.glob("scene_*.npz"))
    size_mb = sum(f.stat().st_size for f in files) / 1e6
    print(f"dataset {out}: {len(files)} scene files, {size_mb:.1f} MB on disk")
    if skipped:
        print(f"skipped {len(skipped)} seed(s) with nothing to learn from (no file written):")
        for _, why in sorted(skipped.items()):
            print(f"  {why}")
    if todo:
        n = len(todo) - len(skipped)
        print(f"generated {n} scenes, {n_views} views, {n_points} grasp points "
              f"({n_points * 14400:,} labels = points x 300 views x 12 angles x 4 depths) in {el:.1f} s")
        print(f"speed: {60 * n / el:.2f} scenes/min, {n_points * 14400 / el:,.0f} labels/s, "
              f"{n_points / el:.1f} grasp points/s ({args.workers} worker(s)); "
              f"labelling {label_s / max(el * args.workers, 1e-9):.0%} of worker time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
