"""Clutter-removal benchmark (the VGN/GIGA protocol) with the whole arm and the real nodes.

    python benchmarks/bench_clutter.py                      # smoke: 2 rounds each of packed and pile
    python benchmarks/bench_clutter.py --rounds 100 --arrangement packed --json out/packed.json

Each round: a seeded clutter scene of --objects objects; per attempt wait for a BestGrasp
from a fresh cloud, /grasp_run/start, judge by ground truth (lifted >= 5 cm and held 2 s),
remove the lifted object, /grasp_run/reset. A round ends when the table is clear, after 2
consecutive failures, or when no grasp is found. Reports GSR = successes / attempts and
DR = removed / total, failures by stage and time per attempt, as JSON and a short summary.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import Counter
from datetime import datetime
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from grasp_run.pick_stack import PickStack, StackOptions  # noqa: E402


def run_round(stack: PickStack, arrangement: str, n_objects: int, seed: int) -> dict:
    stack.reset_scene("clutter", arrangement, n_objects, seed)
    stack.reset_arm()
    total = len(stack.objects())
    attempts, failures_in_a_row = [], 0
    while stack.objects() and failures_in_a_row < 2:
        att = stack.attempt()
        attempts.append({"success": att.success, "stage": att.stage, "object": att.object_name,
                         "seconds": round(att.seconds, 2)})
        print(f"    attempt {len(attempts)}: {att.stage} ({att.seconds:.1f} s)")
        if att.stage == "no_grasp":
            break
        if att.success:
            stack.remove(att.object_name)
            failures_in_a_row = 0
        else:
            failures_in_a_row += 1
        stack.reset_arm()
    removed = sum(a["success"] for a in attempts)
    return {"arrangement": arrangement, "seed": seed, "objects": total, "removed": removed,
            "attempts": attempts}


def summarize(rounds: list[dict]) -> dict:
    attempts = [a for r in rounds for a in r["attempts"]]
    successes = sum(a["success"] for a in attempts)
    total = sum(r["objects"] for r in rounds)
    return {"rounds": len(rounds), "attempts": len(attempts), "successes": successes,
            "GSR": successes / len(attempts) if attempts else 0.0,
            "DR": sum(r["removed"] for r in rounds) / total if total else 0.0,
            "failures_by_stage": dict(Counter(a["stage"] for a in attempts if not a["success"])),
            "seconds_per_attempt_median": statistics.median([a["seconds"] for a in attempts])
            if attempts else None}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2, help="rounds per arrangement (100 for the figure)")
    parser.add_argument("--arrangement", choices=["packed", "pile", "both"], default="both")
    parser.add_argument("--objects", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1000, help="seed of the first round")
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--random-weights", action="store_true", help="harness smoke test only")
    parser.add_argument("--real-time-factor", type=float, default=1.0)
    parser.add_argument("--out", type=Path, default=None, help="logs folder")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    args = parser.parse_args()
    out_dir = (args.out or REPO_ROOT / "out" / f"clutter-{datetime.now():%Y%m%d-%H%M%S}").resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    arrangements = ["packed", "pile"] if args.arrangement == "both" else [args.arrangement]
    stack = PickStack(StackOptions(world="clutter", seed=args.seed, objects=args.objects,
                                   checkpoint=args.checkpoint, random_weights=args.random_weights,
                                   real_time_factor=args.real_time_factor), out_dir)
    results: dict[str, list[dict]] = {a: [] for a in arrangements}
    try:
        stack.start()
        for arrangement in arrangements:
            for i in range(args.rounds):
                seed = args.seed + i
                print(f"{arrangement} round {i + 1}/{args.rounds} (seed {seed})")
                results[arrangement].append(run_round(stack, arrangement, args.objects, seed))
    finally:
        left = stack.stop()
    report = {"args": {k: str(v) for k, v in vars(args).items()},
              "summary": {a: summarize(r) for a, r in results.items()}, "rounds": results,
              "processes_left": left, "logs": str(out_dir)}
    path = args.json or out_dir / "clutter.json"
    path.write_text(json.dumps(report, indent=2))
    for a, s in report["summary"].items():
        print(f"{a}: GSR {s['GSR']:.1%} ({s['successes']}/{s['attempts']}), DR {s['DR']:.1%}, "
              f"failures {s['failures_by_stage']}, median {s['seconds_per_attempt_median']} s/attempt")
    print(f"results: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
