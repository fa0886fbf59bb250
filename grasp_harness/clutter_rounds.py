"""Clutter-removal rounds (the VGN/GIGA protocol) on a running PickStack, and their summary.

A round: a seeded clutter scene; per attempt a fresh BestGrasp, /grasp_run/start, ground
truth, removal of the lifted object, /grasp_run/reset. It ends when the table is clear,
after 2 consecutive failures, or when no grasp is found. GSR = successes / attempts,
DR = removed / total. As in the demo, a refusal (screening found no feasible candidate, the
arm did not move) is screened again on fresh detections, up to `detections` in all; only
then does it count as one failed attempt (stage "screening"). With no grasp from the
observation pose, the camera looks from up to `looks` look-around poses before the round
ends as "no grasp found".
Used by benchmarks/bench_clutter.py and scripts/eval_model.py --sim.
"""

from __future__ import annotations

import statistics
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from grasp_harness.pick_stack import DEFAULT_DETECTIONS, DEFAULT_LOOKS, PickStack, StackOptions


def run_sets(opts: StackOptions, out_dir: Path, sets: list[tuple[str, str, int]], rounds: int,
             first_seed: int, detections: int = DEFAULT_DETECTIONS, looks: int = DEFAULT_LOOKS,
             on_round: Callable[[dict[str, list[dict]]], None] | None = None
             ) -> tuple[dict[str, list[dict]], list[str]]:
    """Starts the stack once and runs `rounds` rounds (seeds first_seed...) of each
    (name, arrangement, object count) set; returns the rounds by name and the names of any
    node that left a process behind. `on_round` gets the rounds so far after each one, so a
    long run that is stopped keeps what it finished."""
    stack = PickStack(opts, out_dir)
    results: dict[str, list[dict]] = {name: [] for name, _, _ in sets}
    try:
        stack.start()
        for name, arrangement, n_objects in sets:
            for i in range(rounds):
                seed = first_seed + i
                print(f"{name} round {i + 1}/{rounds} (seed {seed})", flush=True)
                results[name].append(run_round(stack, arrangement, n_objects, seed, detections,
                                                looks))
                if on_round:
                    on_round(results)
    finally:
        left = stack.stop()
    return results, left


def run_round(stack: PickStack, arrangement: str, n_objects: int, seed: int,
              detections: int = DEFAULT_DETECTIONS, looks: int = DEFAULT_LOOKS) -> dict:
    stack.reset_scene("clutter", arrangement, n_objects, seed)
    total = len(stack.objects())
    attempts, failures_in_a_row = [], 0
    # an attempt from wherever a failed reset left the arm would blame the grasp pipeline,
    # so the round ends there and says so
    reset_failed = _failed_reset(stack)
    while reset_failed is None and stack.objects() and failures_in_a_row < 2:
        att = stack.pick(detections, looks=looks)
        why = None if att.success else failure_line(att.message)
        attempts.append({"success": att.success, "stage": att.stage, "object": att.object_name,
                         "seconds": round(att.seconds, 2), "detections": att.detections,
                         "why": why})
        print(f"    attempt {len(attempts)}: {att.stage} ({att.seconds:.1f} s, "
              f"{att.detections} detection(s))" + (f": {why}" if why else ""))
        if att.stage == "no_grasp":
            break
        if att.success:
            stack.remove(att.object_name)
            failures_in_a_row = 0
        else:
            failures_in_a_row += 1
        reset_failed = _failed_reset(stack)
    removed = sum(a["success"] for a in attempts)
    # what the round could not pick, to tell (say) flat objects the network misses from
    # objects it tried and dropped
    left = [{"name": o.name, "shape": o.shape, "top_z_m": round(o.top_z, 4)}
            for o in stack.objects()]
    return {"arrangement": arrangement, "seed": seed, "objects": total, "removed": removed,
            "attempts": attempts, "left": left, "reset_failed": reset_failed}


def _failed_reset(stack: PickStack) -> str | None:
    """Resets the arm; None when that worked, else the executor's message (printed)."""
    ok, message = stack.reset_arm()
    if ok:
        return None
    print(f"    arm reset failed, round ended: {message}")
    return message or "arm reset failed"


def failure_line(message: str) -> str:
    """The line of an attempt's message that says why it failed."""
    lines = [ln.strip() for ln in message.splitlines() if ln.strip()]
    for ln in lines:
        if ln.startswith(("failed:", "no feasible candidate", "no grasp", "ground truth:")):
            return ln
    return lines[0] if lines else ""


def merge_rounds(results: list[dict[str, list[dict]]]) -> dict[str, list[dict]]:
    """The rounds of several runs (arrangement -> rounds each), by arrangement; a seed run
    twice in one arrangement raises ValueError (it would count one scene twice)."""
    merged: dict[str, list[dict]] = {}
    for rounds in results:
        for arrangement, rs in rounds.items():
            merged.setdefault(arrangement, []).extend(rs)
    for arrangement, rs in merged.items():
        seeds = [r["seed"] for r in rs]
        twice = sorted({s for s in seeds if seeds.count(s) > 1})
        if twice:
            raise ValueError(f"{arrangement} seeds {twice} appear more than once")
    return merged


def summarize(rounds: list[dict]) -> dict:
    """GSR over the attempts that called /grasp_run/start: a round that ends because no
    grasp was found made no attempt there (VGN/GIGA). That ending is counted on its own, and
    GSR_with_no_grasp keeps the stricter figure that counts it as a failed attempt."""
    every = [a for r in rounds for a in r["attempts"]]
    attempts = [a for a in every if a["stage"] != "no_grasp"]
    successes = sum(a["success"] for a in attempts)
    total = sum(r["objects"] for r in rounds)
    firsts = [r["attempts"][0]["success"] for r in rounds if r["attempts"]]
    return {"rounds": len(rounds), "attempts": len(attempts), "successes": successes,
            "first_attempt_success": sum(firsts) / len(rounds) if rounds else 0.0,
            "GSR": successes / len(attempts) if attempts else 0.0,
            "DR": sum(r["removed"] for r in rounds) / total if total else 0.0,
            "failures_by_stage": dict(Counter(a["stage"] for a in attempts if not a["success"])),
            "rounds_ended_no_grasp": len(every) - len(attempts),
            "rounds_ended_reset_failed": sum(bool(r.get("reset_failed")) for r in rounds),
            "GSR_with_no_grasp": successes / len(every) if every else 0.0,
            "refusals_retried": sum(a.get("detections", 1) - 1 for a in attempts),
            "seconds_per_attempt_median": statistics.median([a["seconds"] for a in attempts])
            if attempts else None}
