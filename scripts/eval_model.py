#!/usr/bin/env python3
"""Evaluate GraspNet weights: offline precision@1 / @10 on held-out synthetic views, or
picks through the whole ROS pipeline in the sim (--sim).

  python scripts/eval_model.py --checkpoint data/runs/v1/graspnet_panda.tar --data data/grasp_v1
  python scripts/eval_model.py --checkpoint ... --data data/grasp_unseen --split unseen --detector
  python scripts/eval_model.py --checkpoint models/graspnet_panda.tar --sim 50   # 50 single-object
                                                   # + 50 packed 5-object clutter rounds

--sim N: N seeded random scenes (seeds 5000...) of each --sim-sets set, run as
clutter-removal rounds (grasp_harness.clutter_rounds): success = lifted >= 5 cm and held 2 s
by ground truth; failures by stage, and objects picked and left by height band (< 20 mm,
20-40 mm, > 40 mm) and by family. Sets: single (one object of the training families,
worlds/families.yaml), unseen (one held-out mesh, random_urdfs 800-999,
worlds/eval_families.yaml: for reporting only, never for tuning), flat (one plate or lying
cylinder under 20 mm tall, worlds/flat_families.yaml), clutter (five, packed), pile (five,
dropped). pick_place itself is scripts/demo.sh --seed N.

Each view's cloud goes through the network and pred_decode (or, with --detector, through
graspnet_ros.grasp_detector.GraspDetector: voxel + resample, the support-plane objectness
prior at the scene's table height when --min-object-height > 0, collision filter, NMS, top-K
as the ROS node does); grasps are sorted (NMS unless --no-nms) and judged twice: by the view's
labels at the nearest template (precision@k, graspnet_train.metrics), and by the label
rule computed at each grasp's own pose on the scene's complete geometry (pose_precision@k,
graspnet_train.pose_judge, as graspnetAPI evaluates), which also says why each of
the best 10 is bad: wrong depth, wrong in-plane angle, collision, no antipodal contact, off
the surface. Split 'unseen' (random_urdfs 800-999) is for this script
only: it is never read by train.py.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
import torch  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data", help="dataset directory (offline precision)")
    ap.add_argument("--sim", type=int, metavar="N", help="N single-object and N clutter rounds in the sim")
    ap.add_argument("--sim-seed", type=int, default=5000, help="seed of the first --sim scene")
    ap.add_argument("--sim-sets", default="single,clutter",
                    help="which --sim sets to run, comma-separated: " + ", ".join(SIM_SETS))
    ap.add_argument("--split", default="val", choices=["val", "unseen", "train"])
    ap.add_argument("--views", type=int, default=None, help="at most this many views")
    ap.add_argument("--num-point", type=int, default=20000)
    ap.add_argument("--no-nms", action="store_true")
    ap.add_argument("--detector", action="store_true", help="full detector pipeline (collision filter, NMS)")
    ap.add_argument("--min-object-height", type=float, default=None,
                    help="--detector and --sim: seeds this high above the table are object seeds [m] "
                         "(default: the detector's, 0.01; 0 = off)")
    ap.add_argument("--detector-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="--sim: a detector parameter over config/graspnet_params.yaml (repeatable)")
    ap.add_argument("--executor-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="--sim: an executor parameter over config/grasp_run_params.yaml "
                         "(repeatable), e.g. look_fuse_views:=1")
    ap.add_argument("--strict-mu", type=float, default=0.6, help="also report precision with mu <= this")
    ap.add_argument("--device", default="auto")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="write the summary here")
    args = ap.parse_args(argv)
    if args.sim:
        return eval_in_sim(args)
    if not args.data:
        ap.error("--data is needed for offline precision (or use --sim N)")

    from graspnet_ros.model.checkpoint import load_checkpoint
    from graspnet_ros.model.decode import pred_decode
    from graspnet_ros.model.graspnet import GraspNet
    from graspnet_train.dataset import GraspViewDataset, scene_files
    from graspnet_train.metrics import evaluate_predictions, objectness_by_height, precision_by_rank
    from graspnet_train.pose_judge import evaluate_poses, scene_geometry
    from graspnet_train.scenes import load_meta

    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device("cuda" if args.device == "auto" and torch.cuda.is_available()
                          else ("cpu" if args.device == "auto" else args.device))
    allow_unseen = args.split == "unseen"
    files = scene_files(args.data, args.split, allow_unseen=allow_unseen)
    if not files:
        print(f"no '{args.split}' scenes in {args.data}", file=sys.stderr)
        return 2
    ds = GraspViewDataset(files, args.num_point, seed=args.seed, allow_unseen=allow_unseen)
    n = len(ds) if args.views is None else min(args.views, len(ds))
    if args.detector:
        from graspnet_ros.grasp_detector import DetectorConfig, GraspDetector
        from graspnet_ros.support_plane import support_plane_in_camera

        cfg = DetectorConfig(checkpoint_path=args.checkpoint, num_point=args.num_point,
                             device=str(device), seed=args.seed, top_k=10)
        if args.min_object_height is not None:
            cfg.min_object_height = args.min_object_height
        det = GraspDetector(cfg)
        print(det.load_report)
    else:
        net = GraspNet()
        print(load_checkpoint(net, args.checkpoint))
        net.to(device).eval()
    res: dict[str, list[float]] = {}
    rank_good: list[list[bool]] = []   # per view: is each of its best 10 grasps good
    geometry: dict[int, object] = {}   # scene file index -> complete geometry (pose judge)
    heights: dict[int, np.ndarray] = {}  # scene file index -> object heights above the table
    seed_counts: dict[str, int] = {}   # objectness on flat and other objects (network only)
    t0 = time.perf_counter()
    with torch.no_grad():
        for i in range(n):
            fi, v = ds.items[i]
            item = ds[i]
            if fi not in geometry:
                geometry[fi] = scene_geometry(load_meta(ds.files[fi]))
                heights[fi] = object_heights(geometry[fi])
            if args.detector:
                cloud = np.load(ds.files[fi])[f"view{v}_cloud"]
                plane = support_plane_in_camera(item["T_wc"].numpy(), geometry[fi].table_z)
                rows = det.detect(cloud, support_plane=plane).grasps.to_array()
            else:
                out = net({"point_clouds": item["point_clouds"][None].to(device)})
                rows = pred_decode(out)[0].cpu().numpy()
                seeds = out["fp2_inds"][0].long().cpu().numpy()
                for key, n_seeds in objectness_by_height(
                        item["point_obj"].numpy()[seeds],
                        out["objectness_score"][0].argmax(0).cpu().numpy() == 1,
                        heights[fi]).items():
                    seed_counts[key] = seed_counts.get(key, 0) + n_seeds
            pts, lvl = item["grasp_points"].numpy(), item["grasp_level"].numpy()
            r = evaluate_predictions(rows, pts, lvl, (1, 10), nms=not args.no_nms)
            rs = evaluate_predictions(rows, pts, lvl, (1, 10), nms=not args.no_nms, max_mu=args.strict_mu)
            r.update({f"strict_{k}": val for k, val in rs.items() if k.startswith("precision")})
            r.update(evaluate_poses(rows, item["T_wc"].numpy().astype(np.float64), geometry[fi],
                                    (1, 10), nms=not args.no_nms, strict_mu=args.strict_mu))
            rank_good.append(r.pop("rank_good"))
            for k, val in r.items():
                res.setdefault(k, []).append(float(val))
            print(f"view {i + 1}/{n} scene {item['scene_seed']} v{v}: p@1 {r['precision@1']:.2f} "
                  f"p@10 {r['precision@10']:.2f}; at the pose: p@1 {r['pose_precision@1']:.2f} "
                  f"p@10 {r['pose_precision@10']:.2f} ({r['num_grasps']} grasps)", flush=True)
    summary = {k: float(np.mean(v)) for k, v in res.items() if not k.startswith("outcome_")}
    outcomes = {k[len("outcome_"):]: int(np.sum(v)) for k, v in res.items() if k.startswith("outcome_")}
    summary["top10_outcomes"] = outcomes   # pose_judge.OUTCOMES: why the best 10 are (not) good
    summary["pose_precision_by_rank"] = precision_by_rank(rank_good, 10)
    if seed_counts:   # seeds the network called an object, on objects < 2 cm tall and the rest
        summary["objectness_recall"] = {
            "flat": seed_counts["hits_flat"] / max(seed_counts["seeds_flat"], 1),
            "other": seed_counts["hits_other"] / max(seed_counts["seeds_other"], 1), **seed_counts}
    summary.update(views=n, split=args.split, checkpoint=args.checkpoint, detector=args.detector,
                   seconds_per_view=(time.perf_counter() - t0) / max(n, 1))
    print(json.dumps(summary, indent=1))
    judged = max(sum(outcomes.values()), 1)
    print("the best 10 grasps of each view, judged at their pose: " +
          ", ".join(f"{k} {v / judged:.0%}" for k, v in outcomes.items()))
    print("good at rank 1..10: " + " ".join("-" if p is None else f"{p:.2f}"
                                             for p in summary["pose_precision_by_rank"]))
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=1))
    return 0


def object_heights(geom) -> np.ndarray:
    """(n_objects,) top of each object above the table [m], from its complete geometry."""
    n = int(geom.obj.max()) + 1
    return np.array([geom.points[geom.obj == i, 2].max() - geom.table_z for i in range(n)])


# --sim sets: name -> (arrangement, objects per round, worlds/<families>.yaml)
SIM_SETS = {"single": ("packed", 1, "families"), "unseen": ("packed", 1, "eval_families"),
            "flat": ("packed", 1, "flat_families"), "clutter": ("packed", 5, "families"),
            "pile": ("pile", 5, "families")}


def eval_in_sim(args) -> int:
    """N removal rounds of each chosen set with the real nodes."""
    from datetime import datetime

    from grasp_harness.clutter_rounds import RoundSet, group_lines, run_sets, summarize
    from grasp_harness.pick_stack import StackOptions

    names = [n.strip() for n in args.sim_sets.split(",") if n.strip()]
    unknown = [n for n in names if n not in SIM_SETS]
    if unknown or not names:
        print(f"--sim-sets: unknown {unknown or names}; choose from {', '.join(SIM_SETS)}",
              file=sys.stderr)
        return 2
    out_dir = REPO / "out" / f"eval-sim-{datetime.now():%Y%m%d-%H%M%S}"
    out_dir.mkdir(parents=True, exist_ok=True)
    detector_params = tuple(args.detector_param) + (
        () if args.min_object_height is None else (f"min_object_height:={args.min_object_height}",))
    opts = StackOptions(world="clutter", seed=args.sim_seed, objects=1, checkpoint=args.checkpoint,
                        detector_params=detector_params,
                        executor_params=tuple(args.executor_param))
    results, left = run_sets(opts, out_dir, [RoundSet(n, *SIM_SETS[n]) for n in names], args.sim,
                             args.sim_seed)
    summary = {name: summarize(rounds) for name, rounds in results.items()}
    report = {"checkpoint": args.checkpoint, "seeds": [args.sim_seed, args.sim_seed + args.sim - 1],
              "detector_params": list(detector_params), "executor_params": args.executor_param,
              "summary": summary,
              "rounds": results, "processes_left": left, "logs": str(out_dir)}
    path = Path(args.json) if args.json else out_dir / "eval_sim.json"
    path.write_text(json.dumps(report, indent=2))
    for name, s in summary.items():
        print(f"{name}: first-attempt success {s['first_attempt_success']:.1%}, GSR {s['GSR']:.1%} "
              f"({s['successes']}/{s['attempts']}), DR {s['DR']:.1%}, failures {s['failures_by_stage']}, "
              f"rounds ended with no grasp {s['rounds_ended_no_grasp']}, "
              f"by a failed arm reset {s['rounds_ended_reset_failed']}")
        print(group_lines(s))
    print(f"results: {path}")
    return 0 if not left else 1


if __name__ == "__main__":
    sys.exit(main())
