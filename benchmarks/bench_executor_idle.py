"""What an idle node's rclpy executor costs beside the sim: CPU per executor kind, side by side.

    python benchmarks/bench_executor_idle.py [--seconds 20] [--json OUT]

What runs: the real sim (pick_place, real time: /clock 100 Hz, /tf and /joint_states 60 Hz,
clouds 2 Hz). Then, one after the other and each in a process of its own, a listener that
subscribes to what the grasp_run executor subscribes to (with use_sim_time, so /clock too)
and serves ten idle services, spun by each of rclpy's executors: MultiThreadedExecutor
(4 threads) and SingleThreadedExecutor; then the grasp_run executor node itself, idle;
last the experimental EventsExecutor (last because it disturbs the domain). For each: the
share of a core it used over --seconds, and the rate of each topic its callbacks saw (a
listener that sees nothing is not a cheap one).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from grasp_harness.probe import RosProbe, wait_ready  # noqa: E402
from grasp_harness.processes import claim_domain_id, cpu_seconds, ros_environment, start_module  # noqa: E402
from ros_common import names  # noqa: E402

KINDS = ("multi_threaded_4", "single_threaded", "events")


def listen(kind: str, seconds: float) -> dict:
    """In a process of its own: one listener node under `kind`; its CPU share and rates."""
    import rclpy
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState, PointCloud2
    from std_srvs.srv import Trigger
    from tf2_msgs.msg import TFMessage

    rclpy.init()
    node = rclpy.create_node(f"bench_listener_{kind}",
                             parameter_overrides=[Parameter("use_sim_time", value=True)])
    seen = {"joint_states": 0, "tf": 0, "cloud": 0}

    def counter(key: str):
        return lambda _msg: seen.__setitem__(key, seen[key] + 1)

    node.create_subscription(JointState, names.JOINT_STATES, counter("joint_states"), 50)
    node.create_subscription(TFMessage, names.TF, counter("tf"), 50)
    node.create_subscription(PointCloud2, names.CLOUD, counter("cloud"), 5)
    for i in range(10):
        node.create_service(Trigger, f"~/idle_{i}", lambda _req, res: res)
    executor = {"multi_threaded_4": lambda: MultiThreadedExecutor(num_threads=4),
                "single_threaded": SingleThreadedExecutor, "events": EventsExecutor}[kind]()
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    time.sleep(3.0)                 # discovery and the first messages
    before, t0, seen0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic(), dict(seen)
    time.sleep(seconds)
    after, t1 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return {"cores": round(cpu / (t1 - t0), 3),
            "rates_hz": {k: round((seen[k] - seen0[k]) / (t1 - t0), 1) for k in seen},
            "node_time_s": round(node.get_clock().now().nanoseconds * 1e-9, 1)}


def executor_node_cores(seconds: float, ros: RosProbe, log_dir: Path) -> float:
    """The grasp_run executor node's CPU share while idle (after it is ready)."""
    proc = start_module("executor", ["grasp_run.executor_node", "--ros-args", "--params-file",
                                     "config/grasp_run_params.yaml", "-p", "use_sim_time:=true"], log_dir)
    try:
        wait_ready(proc, ros, None, names.START, 120)
        time.sleep(3.0)
        c0, t0 = cpu_seconds(proc.pid), time.monotonic()
        time.sleep(seconds)
        return round((cpu_seconds(proc.pid) - c0) / (time.monotonic() - t0), 3)
    finally:
        proc.stop()


def run_listener(kind: str, seconds: float) -> dict:
    out = subprocess.run([sys.executable, __file__, "--listen", kind, "--seconds", str(seconds)],
                         capture_output=True, text=True, timeout=seconds + 60, env=dict(os.environ))
    result = json.loads(out.stdout.strip().splitlines()[-1])
    print(f"{kind:18s} {result['cores']:.3f} cores, callbacks/s {result['rates_hz']}", flush=True)
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="measured seconds per listener")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--listen", choices=KINDS, help=argparse.SUPPRESS)   # the child's role
    args = ap.parse_args()
    if args.listen:
        print(json.dumps(listen(args.listen, args.seconds)), flush=True)
        os._exit(0)     # an EventsExecutor thread may not stop on its own

    domain, _lock = claim_domain_id()
    os.environ.update(ros_environment(domain))
    log_dir = Path(tempfile.mkdtemp(prefix="bench_executor_idle_"))
    ros = RosProbe("bench_executor_idle")
    sim = start_module("panda_sim", ["panda_sim.sim_node", "--ros-args", "--params-file",
                                     "config/sim_params.yaml", "-p", "real_time_factor:=1.0"], log_dir)
    results: dict[str, dict] = {}
    try:
        wait_ready(sim, ros, names.JOINT_STATES, names.SIM_RESET, 120)
        for kind in KINDS[:2]:
            results[kind] = run_listener(kind, args.seconds)
        cores = executor_node_cores(args.seconds, ros, log_dir)
        results["grasp_run_executor_node"] = {"cores": cores}
        print(f"{'executor node':18s} {cores:.3f} cores (idle, SingleThreadedExecutor)", flush=True)
        # Last: a listener under the EventsExecutor spun without receiving anything, and the
        # next process of the domain could not open its shared-memory port afterwards.
        results[KINDS[2]] = run_listener(KINDS[2], args.seconds)
    finally:
        ros.shutdown()
        sim.stop()
    summary = {"cpu_count": os.cpu_count(), "seconds": args.seconds, "results": results}
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
