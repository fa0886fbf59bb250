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

import math
import re
import statistics
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

from grasp_harness.pick_stack import DEFAULT_DETECTIONS, DEFAULT_LOOKS, PickStack, StackOptions
from panda_sim.world import load_world

# The table every clutter scene stands on (the sim builds clutter on the pick_place table).
TABLE_TOP_Z_M = load_world("pick_place").table.top_z
# Object height above the table [m]: flat objects are the network's hardest case.
HEIGHT_BANDS_M = (("< 20 mm", -math.inf, 0.02), ("20-40 mm", 0.02, 0.04), ("> 40 mm", 0.04, math.inf))


class RoundSet(NamedTuple):
    """Rounds of one kind: a name for the results, the arrangement, objects per round and
    the sim's object-family list (worlds/<families>.yaml; "" = the sim's parameter)."""

    name: str
    arrangement: str
    objects: int
    families: str = ""


def run_sets(opts: StackOptions, out_dir: Path, sets: list[RoundSet | tuple], rounds: int,
             first_seed: int, detections: int = DEFAULT_DETECTIONS, looks: int = DEFAULT_LOOKS,
             on_round: Callable[[dict[str, list[dict]]], None] | None = None
             ) -> tuple[dict[str, list[dict]], list[str]]:
    """Starts the stack once and runs `rounds` rounds (seeds first_seed...) of each set;
    returns the rounds by set name and the names of any node that left a process behind.
    `on_round` gets the rounds so far after each one, so a long run that is stopped keeps
    what it finished."""
    sets = [RoundSet(*s) for s in sets]
    stack = PickStack(opts, out_dir)
    results: dict[str, list[dict]] = {s.name: [] for s in sets}
    try:
        stack.start()
        for s in sets:
            for i in range(rounds):
                seed = first_seed + i
                print(f"{s.name} round {i + 1}/{rounds} (seed {seed})", flush=True)
                results[s.name].append(run_round(stack, s.arrangement, s.objects, seed,
                                                 detections, looks, s.families))
                if on_round:
                    on_round(results)
    finally:
        left = stack.stop()
    return results, left


def run_round(stack: PickStack, arrangement: str, n_objects: int, seed: int,
              detections: int = DEFAULT_DETECTIONS, looks: int = DEFAULT_LOOKS,
              families: str = "") -> dict:
    stack.reset_scene("clutter", arrangement, n_objects, seed, families)
    placed = [{"name": o.name, "family": family_of(o.name), "shape": o.shape,
               "height_m": round(o.top_z - TABLE_TOP_Z_M, 4)} for o in stack.objects()]
    total = len(placed)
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
    return {"arrangement": arrangement, "families": families, "seed": seed, "objects": total,
            "removed": removed, "attempts": attempts, "placed": placed, "left": left,
            "reset_failed": reset_failed}


def family_of(name: str) -> str:
    """The family an object of a clutter scene was drawn from: its name is
    <family>_<index>, with _rand<mesh id> after it for meshes (panda_sim.clutter)."""
    m = re.fullmatch(r"(.+)_\d{2}(_rand\d{3})?", name)
    return m.group(1) if m else name


def height_band(height_m: float) -> str:
    return next(name for name, lo, hi in HEIGHT_BANDS_M if lo <= height_m < hi)


def round_ending(r: dict) -> str:
    """Why a round stopped: cleared, no grasp, two failures or reset failed."""
    if r.get("reset_failed"):
        return "reset failed"
    if r["attempts"] and r["attempts"][-1]["stage"] == "no_grasp":
        return "no grasp"
    return "two failures" if r.get("left") else "cleared"


def objects_by(rounds: list[dict], key: Callable[[dict], str]) -> dict[str, dict]:
    """Per group of placed objects (key of a `placed` entry): objects placed and picked,
    and for the objects left on the table how their round ended. A one-object round also
    counts its first attempt and how it failed, which then belongs to that object."""
    groups: dict[str, dict] = {}
    for r in rounds:
        left = {o["name"] for o in r.get("left", [])}
        for o in r.get("placed", []):
            g = groups.setdefault(key(o), {"objects": 0, "picked": 0, "left_when": Counter(),
                                           "alone": 0, "alone_first_attempt": 0,
                                           "alone_failed_at": Counter()})
            g["objects"] += 1
            g["picked"] += o["name"] not in left
            if o["name"] in left:
                g["left_when"][round_ending(r)] += 1
            if r["objects"] == 1 and r["attempts"]:
                first = r["attempts"][0]
                g["alone"] += 1
                g["alone_first_attempt"] += first["success"]
                if not first["success"]:
                    g["alone_failed_at"][first["stage"]] += 1
    for g in groups.values():
        g["picked_share"] = g["picked"] / g["objects"]
        g["left_when"] = dict(g["left_when"])
        g["alone_failed_at"] = dict(g["alone_failed_at"])
    return dict(sorted(groups.items()))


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
    detector = [ln for ln in lines if ln.startswith("the detector's last reason:")]
    if detector:     # no grasp: what the detector said beats where the camera looked
        return detector[-1]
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


def _group_line(name: str, g: dict) -> str:
    """'< 20 mm 8/10 picked (alone: 7/9 first attempt), left: no grasp 2'."""
    line = f"{name} {g['picked']}/{g['objects']} picked"
    if g["alone"]:
        line += f" (alone: {g['alone_first_attempt']}/{g['alone']} first attempt)"
    if g["left_when"]:
        line += ", left: " + ", ".join(f"{k} {v}" for k, v in g["left_when"].items())
    return line


def group_lines(summary: dict) -> str:
    """Two printable lines: a summary's objects by height band and by family."""
    return "\n".join(f"  by {title}: " + "; ".join(_group_line(k, g) for k, g in groups.items())
                     for title, groups in (("height", summary["by_height"]),
                                           ("family", summary["by_family"])))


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
            if attempts else None,
            "by_height": objects_by(rounds, lambda o: height_band(o["height_m"])),
            "by_family": objects_by(rounds, lambda o: o["family"])}
