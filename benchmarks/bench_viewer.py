"""What the browser view costs the detector: cycle time without and with the viewer, side by side.

    python benchmarks/bench_viewer.py [--phase-s 60] [--repeats 2] [--json OUT]

What runs: the real sim (pick_place, real time) and the real detector with the shipped
weights at rate_hz 10, so it runs flat out and the interval between two BestGrasps is its
cycle time. Three conditions alternate in one run (ABCABC, so a drift of the shared
machine falls on all of them): no viewer; the viewer node with no page open (it still
converts every cloud); the viewer with a headless Chromium showing the page (software
GL on the same CPU cores: the worst case, a laptop's browser draws on its GPU). Each
phase drops its first --warmup-s. Also measured with the page open: how often the
page's cloud changes (the panel's cloud stamp, read from the page every 0.1 s).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import threading
import time
from datetime import datetime
from pathlib import Path

import numpy as np
from grasp_interfaces.msg import BestGrasp

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from grasp_harness.browser import HeadlessBrowser  # noqa: E402
from grasp_harness.probe import RosProbe, wait_ready  # noqa: E402
from grasp_harness.processes import (  # noqa: E402
    claim_domain_id,
    cpu_seconds,
    group_members,
    ros_environment,
    start_module,
    wait_log,
)
from ros_common import names  # noqa: E402
from ros_common.qos import latched  # noqa: E402

CONDITIONS = ("no viewer", "viewer, no page", "viewer + headless page")
STAMP = re.compile(r"stamp (\d+\.\d+) s")


def cpu_s(pids: dict[str, list[int]]) -> dict[str, float]:
    """User + system CPU seconds so far of each named group of processes."""
    return {name: sum(cpu_seconds(pid) or 0.0 for pid in group) for name, group in pids.items()}


def measure_phase(arrivals: list[float], lock: threading.Lock, seconds: float, warmup_s: float,
                  browser: HeadlessBrowser | None, pids: dict[str, list[int]]) -> dict:
    """BestGrasp intervals [s] over one phase (after warm-up), the page's cloud rate, and each
    process group's share of a core."""
    time.sleep(warmup_s)
    cpu0 = cpu_s(pids)
    t0 = time.monotonic()
    stamps, page_polls = set(), 0
    while time.monotonic() - t0 < seconds:
        if browser is not None:
            m = STAMP.search(browser.evaluate("document.body.innerText") or "")
            page_polls += 1
            if m:
                stamps.add(m.group(1))
        time.sleep(0.1)
    t1 = time.monotonic()
    cpu1 = cpu_s(pids)
    with lock:
        times = [t for t in arrivals if t0 <= t <= t1]
    intervals = np.diff(times)
    out = {"cycles": len(intervals), "intervals_s": [round(float(v), 3) for v in intervals],
           "cores": {k: round((cpu1[k] - cpu0[k]) / (t1 - t0), 3) for k in cpu0}}
    if browser is not None:
        out["page_cloud_updates_hz"] = round((len(stamps) - 1) / (t1 - t0), 2) if stamps else 0.0
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phase-s", type=float, default=60.0, help="measured seconds per phase")
    ap.add_argument("--warmup-s", type=float, default=15.0, help="seconds dropped at each phase's start")
    ap.add_argument("--repeats", type=int, default=2, help="rounds of the three conditions")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    domain, _lock = claim_domain_id()
    os.environ.update(ros_environment(domain))
    log_dir = Path(tempfile.mkdtemp(prefix="bench_viewer_"))
    ros = RosProbe("bench_viewer")
    nodes = [start_module("panda_sim", ["panda_sim.sim_node", "--ros-args", "--params-file", "config/sim_params.yaml",
                                "-p", "real_time_factor:=1.0"], log_dir)]
    wait_ready(nodes[0], ros, names.JOINT_STATES, names.SIM_RESET, 120)
    nodes.append(start_module("detector", ["graspnet_ros.detector_node", "--ros-args", "--params-file",
                                   "config/graspnet_params.yaml", "-p", "use_sim_time:=true",
                                   "-p", "rate_hz:=10.0"], log_dir))
    wait_ready(nodes[1], ros, names.BEST_GRASP, None, 180)
    arrivals: list[float] = []
    lock = threading.Lock()

    def on_best(_msg) -> None:
        with lock:
            arrivals.append(time.monotonic())

    ros.node.create_subscription(BestGrasp, names.BEST_GRASP, on_best, latched())
    phases: dict[str, list[dict]] = {c: [] for c in CONDITIONS}
    try:
        for _ in range(args.repeats):
            for condition in CONDITIONS:
                viewer = browser = None
                if condition != "no viewer":
                    viewer = start_module("grasp_viewer", ["grasp_view.viewer_node", "--ros-args", "-p", "port:=0",
                                                   "-p", "use_sim_time:=true"], log_dir)
                    url = re.search(r"open (http://\S+)", wait_log(viewer, r"viewer: open http://", 60)).group(1)
                    if condition == CONDITIONS[2]:
                        browser = HeadlessBrowser()
                        browser.open(url)
                print(f"measuring: {condition}", flush=True)
                pids = {"sim": [nodes[0].pid], "detector": [nodes[1].pid]}
                if viewer is not None:
                    pids["viewer"] = [viewer.pid]
                if browser is not None:
                    pids["browser"] = browser.processes()
                phases[condition].append(measure_phase(arrivals, lock, args.phase_s, args.warmup_s, browser,
                                                       pids))
                if browser is not None:
                    browser.stop()
                if viewer is not None:
                    viewer.stop()
    finally:
        ros.shutdown()
        for n in reversed(nodes):
            n.stop()
    left = [n.name for n in nodes if group_members(n.pgid)]
    baseline = float(np.median([v for p in phases[CONDITIONS[0]] for v in p["intervals_s"]]))
    summary = {}
    for condition, runs in phases.items():
        intervals = [v for p in runs for v in p["intervals_s"]]
        median = float(np.median(intervals)) if intervals else float("nan")
        cores = {k: round(float(np.mean([p["cores"][k] for p in runs])), 3) for k in runs[0]["cores"]}
        summary[condition] = {"cycles": len(intervals), "cycle_median_s": round(median, 3),
                              "vs_no_viewer": round(median / baseline, 3), "cores": cores,
                              **({"page_cloud_updates_hz": [p["page_cloud_updates_hz"] for p in runs]}
                                 if "page_cloud_updates_hz" in runs[0] else {})}
    report = {"when": datetime.now().isoformat(timespec="seconds"), "cpu_count": os.cpu_count(),
              "args": {k: str(v) for k, v in vars(args).items()}, "summary": summary, "phases": phases,
              "processes_left": left, "logs": str(log_dir)}
    for condition, s in summary.items():
        extra = f", page cloud updates {s['page_cloud_updates_hz']} Hz" if "page_cloud_updates_hz" in s else ""
        cores = ", ".join(f"{k} {v:.2f}" for k, v in s["cores"].items())
        print(f"{condition:<24} detector cycle median {s['cycle_median_s']:.3f} s over {s['cycles']} cycles "
              f"({s['vs_no_viewer']:.2f}x no viewer); cores used: {cores}{extra}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
        print(f"results: {args.json}")
    return 0 if not left else 1


if __name__ == "__main__":
    sys.exit(main())
