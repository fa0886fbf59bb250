#!/usr/bin/env python3
"""Checks the analytic grasp labels (graspnet_train.labels) in physics, per object family and height.

  python scripts/check_labels.py --json out/check_labels.json
  python scripts/check_labels.py --families flat rod --grasps-per-family 60

Each family gets single-object scenes (one seed each: the object drawn as the clutter
generator draws it, settled on the training table), labelled by GraspLabeler on the
object's complete geometry. Label-positive grasps (level > 0) and two kinds of
label-negative grasps are tried by graspnet_train.physics_labels.try_grasp:
"collision" (antipodal, but the open hand or its approach corridor meets the table or the
object) and "not antipodal" (collision-free, but no friction level <= 1.2 closes it).
Printed and written (--json): per family and object height band, the positives and the
fraction that succeed in physics, the negatives and the fraction that fail, outcome counts.

Families: box, cylinder, mesh from worlds/families.yaml (random_urdfs 0-799 only; 800-999
are held out and refused), flat (boxes 8-20 mm tall, 30-70 mm footprint, lying flat) and
rod (cylinders 15-30 mm across and 40-100 mm long, dropped so they lie on their side).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from graspnet_train.labels import DEPTHS, MU_LEVELS, GraspLabeler, SceneGeometry  # noqa: E402
from graspnet_train.physics_labels import OUTCOMES, settle_object, try_grasp  # noqa: E402
from graspnet_train.scenes import check_training_world, object_surface  # noqa: E402
from panda_sim.clutter import generate_clutter  # noqa: E402
from panda_sim.world import Family, TableSpec, load_families  # noqa: E402
from ros_common.voxels import voxel_first_indices  # noqa: E402

EXTRA_FAMILIES = {
    "flat": Family("flat", "box", size_xy=(0.03, 0.07), size_z=(0.008, 0.02), mass_kg=(0.03, 0.10)),
    "rod": Family("rod", "cylinder", size_xy=(0.015, 0.03), size_z=(0.04, 0.10), mass_kg=(0.02, 0.10)),
}
# 'packed' stands objects upright, 'pile' drops them in a random orientation; None = either
ARRANGEMENT = {"flat": "packed", "rod": "pile"}
BANDS = ((0.0, 0.02, "<20mm"), (0.02, 0.04, "20-40mm"), (0.04, np.inf, ">40mm"))
KINDS = ("positive", "collision", "not antipodal")
SURFACE_SPACING = 0.005   # as SceneConfig
GRASP_SPACING = 0.012
PILE_PROB = 0.5


def families_by_name() -> dict[str, Family]:
    fams = {f.name: f for f in load_families()}
    fams.update(EXTRA_FAMILIES)
    return fams


def height_band(height_m: float) -> str:
    return next(name for lo, hi, name in BANDS if lo <= height_m < hi)


def single_object(fam: Family, seed: int, rng: np.random.Generator):
    """A settled single-object world of family `fam` (None if it left the table)."""
    arrangement = ARRANGEMENT.get(fam.name) or ("pile" if rng.random() < PILE_PROB else "packed")
    world = generate_clutter(arrangement, 1, seed, families=[fam], table=TableSpec())
    check_training_world(world)
    spec = settle_object(world.objects[0])
    t = world.table
    if not (t.x_range[0] < spec.position[0] < t.x_range[1] and t.y_range[0] < spec.position[1] < t.y_range[1]):
        return None, arrangement
    world.objects = [spec]
    return world, arrangement


def sample(mask: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """(k, 4) indices (point, view, angle, depth) of up to n entries of mask, uniformly."""
    idx = np.flatnonzero(mask)
    pick = rng.choice(idx, size=min(n, len(idx)), replace=False) if len(idx) else idx
    return np.stack(np.unravel_index(np.sort(pick), mask.shape), axis=1)


def check_family(name: str, fam: Family, labeler: GraspLabeler, n_objects: int, grasps: int, seed: int,
                 log) -> tuple[list[dict], dict]:
    """Trial records of one family and its timing."""
    per_obj = {"positive": -(-grasps // (2 * n_objects)), "collision": -(-grasps // (4 * n_objects)),
               "not antipodal": -(-grasps // (4 * n_objects))}
    records, label_s, trial_s, n_trials = [], 0.0, 0.0, 0
    for k in range(n_objects):
        obj_seed = seed * 1000 + k
        rng = np.random.default_rng([seed, k, sum(map(ord, name))])
        world, arrangement = single_object(fam, obj_seed, rng)
        if world is None:
            log(f"  {name} seed {obj_seed}: left the table, skipped")
            continue
        spec = world.objects[0]
        T = np.eye(4)
        T[:3, 3] = spec.position
        T[:3, :3] = Rotation.from_euler("xyz", spec.rpy).as_matrix()
        t0 = time.perf_counter()
        P, N = object_surface(spec, T, SURFACE_SPACING, rng)
        table_z = world.table.top_z
        geom = SceneGeometry(P, N, np.zeros(len(P), np.int64), table_z)
        gp = voxel_first_indices(P, GRASP_SPACING)
        gp = gp[P[gp, 2] > table_z + 0.004]
        labels = labeler.label(geom, P[gp], np.zeros(len(gp), np.int64), N[gp], with_tolerance=False)
        label_s += time.perf_counter() - t0
        height = float(P[:, 2].max() - table_z)
        band = height_band(height)
        masks = {"positive": labels.level > 0,
                 "collision": (labels.quality > 0) & labels.collision,
                 "not antipodal": (labels.quality == 0) & ~labels.collision}
        counts = {kind: int(m.sum()) for kind, m in masks.items()}
        t1 = time.perf_counter()
        for kind in KINDS:
            for pi, vi, ai, di in sample(masks[kind], per_obj[kind], rng):
                G = np.eye(4)
                G[:3, :3] = labeler.R[vi, ai]
                G[:3, 3] = labels.points[pi]
                trial = try_grasp(world, G, depth_m=DEPTHS[di])
                q = int(labels.quality[pi, vi, ai, di])
                records.append(dict(family=name, seed=obj_seed, band=band, height_m=round(height, 4), kind=kind,
                                    mu=MU_LEVELS[q - 1] if q else None, depth_m=DEPTHS[di],
                                    label_width_m=round(float(labels.width[pi, vi, ai, di]), 4),
                                    outcome=trial.outcome, contact_with=trial.contact_with,
                                    gap_m=None if np.isnan(trial.gap_m) else round(trial.gap_m, 4),
                                    rotation=G[:3, :3].ravel().tolist(), point=G[:3, 3].tolist()))
                n_trials += 1
        trial_s += time.perf_counter() - t1
        log(f"  {name} seed {obj_seed} ({arrangement}, {spec.shape} {np.round(spec.size, 3).tolist()}, "
            f"height {height * 1000:.0f} mm): {len(gp)} points, labels {counts}")
    return records, dict(label_s=label_s, trial_s=trial_s, trials=n_trials)


def summarise(records: list[dict]) -> list[dict]:
    """Rows per (family, band) and per family ('all'): counts, agreement fractions, outcomes."""
    rows = []
    keys = sorted({(r["family"], r["band"]) for r in records}, key=lambda k: (k[0], [b[2] for b in BANDS].index(k[1])))
    for fam in dict.fromkeys(k[0] for k in keys):
        for band in [b for f, b in keys if f == fam] + ["all"]:
            sel = [r for r in records if r["family"] == fam and (band == "all" or r["band"] == band)]
            row = dict(family=fam, band=band)
            for kind in KINDS:
                rs = [r for r in sel if r["kind"] == kind]
                ok = sum(r["outcome"] == "success" for r in rs)
                agree = ok if kind == "positive" else len(rs) - ok
                row[kind] = dict(n=len(rs), agree=agree, agree_frac=round(agree / len(rs), 3) if rs else None,
                                 outcomes=dict(Counter(r["outcome"] for r in rs)))
            rows.append(row)
    return rows


def by_mu(records: list[dict]) -> dict:
    """Success fraction of the positives per family and label friction level."""
    out = {}
    for fam in dict.fromkeys(r["family"] for r in records):
        out[fam] = {}
        for mu in MU_LEVELS:
            rs = [r for r in records if r["family"] == fam and r["kind"] == "positive" and r["mu"] == mu]
            if rs:
                ok = sum(r["outcome"] == "success" for r in rs)
                out[fam][str(mu)] = dict(n=len(rs), success=round(ok / len(rs), 3))
    return out


def print_table(rows: list[dict], mu_rows: dict) -> None:
    def frac(c):
        return f"{c['agree_frac']:.2f}" if c["n"] else "  - "

    print(f"\n{'family':9s} {'band':8s} | {'pos':>4s} {'succeed':>7s} | {'coll':>4s} {'fail':>5s} | "
          f"{'nonap':>5s} {'fail':>5s}")
    for r in rows:
        p, c, n = r["positive"], r["collision"], r["not antipodal"]
        print(f"{r['family']:9s} {r['band']:8s} | {p['n']:4d} {frac(p):>7s} | {c['n']:4d} {frac(c):>5s} | "
              f"{n['n']:5d} {frac(n):>5s}")
    short = {"success": "ok", "contact on approach": "contact", "closed on nothing": "empty",
             "slipped on lift": "slip", "dropped on shake": "drop"}
    print("\noutcomes per family (ok / contact on approach / closed on nothing / slipped on lift / dropped on shake):")
    for r in rows:
        if r["band"] != "all":
            continue
        parts = []
        for kind in KINDS:
            o = r[kind]["outcomes"]
            parts.append(f"{kind}: " + " ".join(f"{short[k]} {o.get(k, 0)}" for k in OUTCOMES))
        print(f"  {r['family']:9s} " + " | ".join(parts))
    print("\npositives' success by label friction level mu (n, fraction):")
    for fam, levels in mu_rows.items():
        print(f"  {fam:9s} " + "  ".join(f"mu {mu}: {v['n']} {v['success']:.2f}" for mu, v in levels.items()))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--families", nargs="+", default=["box", "cylinder", "mesh", "flat", "rod"])
    ap.add_argument("--grasps-per-family", type=int, default=200,
                    help="trials per family: half positives, a quarter of each negative kind")
    ap.add_argument("--objects-per-family", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, help="write the summary and every trial here")
    args = ap.parse_args(argv)
    fams = families_by_name()
    unknown = [f for f in args.families if f not in fams]
    if unknown:
        ap.error(f"unknown families {unknown}; known: {sorted(fams)}")

    t0 = time.perf_counter()
    labeler = GraspLabeler()
    records, timing = [], {}
    for name in args.families:
        print(f"{name}:", flush=True)
        recs, timing[name] = check_family(name, fams[name], labeler, args.objects_per_family,
                                          args.grasps_per_family, args.seed, lambda s: print(s, flush=True))
        records += recs
    wall = time.perf_counter() - t0
    rows, mu_rows = summarise(records), by_mu(records)
    print_table(rows, mu_rows)
    n_trials = sum(t["trials"] for t in timing.values())
    trial_s = sum(t["trial_s"] for t in timing.values())
    label_s = sum(t["label_s"] for t in timing.values())
    per_trial = trial_s / max(n_trials, 1)
    print(f"\n{n_trials} trials, {per_trial:.3f} s per trial; labelling {label_s:.1f} s; wall time {wall:.1f} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(dict(args={k: (str(v) if isinstance(v, Path) else v)
                                                   for k, v in vars(args).items()},
                                             wall_s=round(wall, 1), per_trial_s=round(per_trial, 4),
                                             label_s=round(label_s, 1), timing=timing, summary=rows,
                                             positive_by_mu=mu_rows, trials=records), indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
