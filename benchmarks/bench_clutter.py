"""Clutter-removal benchmark (the VGN/GIGA protocol) with the whole arm and the real nodes.

    python benchmarks/bench_clutter.py                      # smoke: 2 rounds each of packed and pile
    python benchmarks/bench_clutter.py --rounds 100 --arrangement packed --json out/packed.json
    python benchmarks/bench_clutter.py --merge a.json b.json    # one summary of runs in chunks

Each round: a seeded clutter scene of --objects objects; per attempt wait for a BestGrasp
from a fresh cloud, /grasp_run/start, judge by ground truth (lifted >= 5 cm and held 2 s),
remove the lifted object, /grasp_run/reset. A round ends when the table is clear, after 2
consecutive failures, or when no grasp is found. Reports GSR = successes / attempts and
DR = removed / total, failures by stage and time per attempt, as JSON and a short summary.
"""

from __future__ import annotations

import argparse
import json
import sys
from datetime import datetime
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from grasp_harness.clutter_rounds import RoundSet, group_lines, merge_rounds, run_sets, summarize  # noqa: E402
from grasp_harness.pick_stack import StackOptions, recording_dir  # noqa: E402
from grasp_view.recording import bag_size_bytes  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2, help="rounds per arrangement (100 for the figure)")
    parser.add_argument("--arrangement", choices=["packed", "pile", "both"], default="both")
    parser.add_argument("--objects", type=int, default=5)
    parser.add_argument("--families", default="families",
                        help="object families: worlds/<name>.yaml (families, eval_families, "
                             "flat_families)")
    parser.add_argument("--seed", type=int, default=1000, help="seed of the first round")
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--random-weights", action="store_true", help="harness smoke test only")
    parser.add_argument("--real-time-factor", type=float, default=1.0)
    parser.add_argument("--detections", type=int, default=3,
                        help="fresh detections screened before a refusal counts as a failed attempt")
    parser.add_argument("--looks", type=int, default=3,
                        help="look-around poses tried when no grasp is found (0: end the round)")
    parser.add_argument("--detector-param", action="append", default=[], metavar="NAME:=VALUE",
                        help="detector parameter over config/graspnet_params.yaml (repeatable), "
                             "e.g. min_object_height:=0.01")
    parser.add_argument("--executor-param", action="append", default=[], metavar="NAME:=VALUE",
                        help="executor parameter over config/grasp_run_params.yaml (repeatable), "
                             "e.g. look_fuse_views:=1")
    parser.add_argument("--out", type=Path, default=None, help="logs folder")
    parser.add_argument("--no-record", action="store_true",
                        help="no MCAP recording of the run (default: <out>/recording)")
    # A frozen cloud is 3.1 MB in the bag and every attempt freezes one: 10 rounds of 5
    # objects are ~170 MB of them; one cloud per 10 s besides would add ~20 MB a minute.
    parser.add_argument("--record-cloud-period", type=float, default=120.0, metavar="S",
                        help="the recording keeps every cloud a pick froze and one per S seconds "
                             "besides (the recorder's cloud_period_s)")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument("--merge", type=Path, nargs="+", metavar="JSON",
                        help="run nothing: summarise the rounds of these results files together")
    args = parser.parse_args()
    if args.merge:
        return merge(args.merge, args.json)
    out_dir = (args.out or REPO_ROOT / "out" / f"clutter-{datetime.now():%Y%m%d-%H%M%S}").resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    arrangements = ["packed", "pile"] if args.arrangement == "both" else [args.arrangement]
    opts = StackOptions(world="clutter", seed=args.seed, objects=args.objects,
                        checkpoint=args.checkpoint, random_weights=args.random_weights,
                        real_time_factor=args.real_time_factor,
                        detector_params=tuple(args.detector_param),
                        executor_params=tuple(args.executor_param), record=not args.no_record,
                        recorder_params=(f"cloud_period_s:={args.record_cloud_period}",))
    path = args.json or out_dir / "clutter.json"
    bag = recording_dir(out_dir) if opts.record else None   # the one the stack will write

    def recording() -> dict | None:
        if bag is None:
            return None
        return {"path": str(bag), "bytes": bag_size_bytes(bag) if bag.is_dir() else 0}

    def write(results: dict[str, list[dict]], **extra) -> dict:
        report = {"args": {k: str(v) for k, v in vars(args).items()},
                  "summary": {a: summarize(r) for a, r in results.items()}, "rounds": results,
                  "logs": str(out_dir), "recording": recording(), **extra}
        path.write_text(json.dumps(report, indent=2))
        return report

    # rewritten after every round ("complete": false) so a stopped run keeps its rounds
    results, left = run_sets(opts, out_dir, [RoundSet(a, a, args.objects, args.families) for a in arrangements],
                             args.rounds, args.seed, args.detections, args.looks,
                             on_round=lambda rs: write(rs, complete=False))
    report = write(results, complete=True, processes_left=left)
    print_summary(report["summary"])
    print(f"results: {path}")
    if bag is not None:
        print(f"recording: {bag} ({report['recording']['bytes'] / 1e6:.1f} MB)")
    return 0


def merge(paths: list[Path], out: Path | None) -> int:
    """One summary per arrangement over several results files (e.g. --seed chunks run in
    different sessions); a seed that appears twice in an arrangement is refused."""
    reports = [json.loads(p.read_text()) for p in paths]
    for p, r in zip(paths, reports):
        if r.get("complete") is False:
            print(f"note: {p} is a run that was stopped; its finished rounds count", file=sys.stderr)
    try:
        rounds = merge_rounds([r["rounds"] for r in reports])
    except ValueError as e:
        print(f"--merge: {e}", file=sys.stderr)
        return 2
    summary = {a: summarize(rs) for a, rs in rounds.items()}
    if out:
        out.write_text(json.dumps({"merged": [str(p) for p in paths], "summary": summary,
                                   "rounds": rounds}, indent=2))
    print_summary(summary)
    return 0


def print_summary(summary: dict[str, dict]) -> None:
    for a, s in summary.items():
        median = s["seconds_per_attempt_median"]
        print(f"{a}: {s['rounds']} rounds, GSR {s['GSR']:.1%} ({s['successes']}/{s['attempts']}), "
              f"DR {s['DR']:.1%}, first attempt {s['first_attempt_success']:.1%}, "
              f"failures {s['failures_by_stage']}, rounds ended with no grasp "
              f"{s['rounds_ended_no_grasp']} (GSR counting them {s['GSR_with_no_grasp']:.1%}), "
              f"arm reset failures {s['rounds_ended_reset_failed']}, "
              f"refusals retried {s['refusals_retried']}, "
              f"median {median if median is None else round(median, 1)} s/attempt")
        print(group_lines(s))


if __name__ == "__main__":
    sys.exit(main())
