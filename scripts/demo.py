"""The main job: start panda_sim, the detector and the executor, and pick every object.

Run it through scripts/demo.sh (setup first). Each round waits for a fresh /best_grasp,
calls /grasp_run/start, judges the result by the simulator's ground truth (/sim/objects:
lifted >= 5 cm and still held 2 s later), removes the lifted object and resets the arm.
Exits 0 only when every object was picked. Ground truth is read here, for judging only.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from datetime import datetime
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

PARTS = {
    "panda_sim.sim_node": "the pybullet scene node (panda_sim)",
    "graspnet_ros.grasp_detector": "the grasp network (graspnet_ros)",
    "graspnet_ros.detector_node": "the detector node (graspnet_ros)",
    "grasp_run.executor_node": "the executor node (grasp_run)",
}
LIFT_MIN_M = 0.05
HOLD_S = 2.0


def module_exists(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # its parent package is missing
        return False


def missing_parts() -> list[str]:
    return [what for module, what in PARTS.items() if not module_exists(module)]


def node_commands(args) -> dict[str, list[str]]:
    sim = ["-m", "panda_sim.sim_node", "--ros-args", "--params-file", "config/sim_params.yaml",
           "-p", f"world:={args.world}", "-p", f"seed:={args.seed}",
           "-p", f"gui:={'true' if args.gui else 'false'}"]
    if args.objects:
        sim += ["-p", f"clutter_num_objects:={args.objects}"]
    detector = ["-m", "graspnet_ros.detector_node", "--ros-args",
                "--params-file", "config/graspnet_params.yaml", "-p", "use_sim_time:=true"]
    if args.checkpoint:
        detector += ["-p", f"checkpoint_path:={args.checkpoint}"]
    if args.random_weights:
        detector += ["-p", "allow_random_weights:=true"]
    executor = ["-m", "grasp_run.executor_node", "--ros-args",
                "--params-file", "config/grasp_run_params.yaml", "-p", "use_sim_time:=true",
                "-p", f"snapshot_dir:={args.out / 'snapshots'}"]
    return {"panda_sim": sim, "detector": detector, "executor": executor}


def object_heights(objects_msg) -> dict[str, float]:
    return {o.name: o.pose.position.z for o in objects_msg.objects}


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Demo:
    """Owns the three node processes and the client probe for one demo run."""

    def __init__(self, args, out_dir: Path):
        from grasp_run.processes import NodeProcess, claim_domain_id, ros_environment

        self.args, self.out_dir = args, out_dir
        domain, self._domain_lock = claim_domain_id()
        os.environ.update(ros_environment(domain))
        self.nodes = {name: NodeProcess(name, argv, out_dir / f"{name}.log", dict(os.environ))
                      for name, argv in node_commands(args).items()}
        self.ros = None

    def start(self) -> None:
        from grasp_run.probe import RosProbe, wait_ready

        self.ros = RosProbe("demo")
        ready = {"panda_sim": ("/joint_states", "/sim/reset"),
                 "detector": ("/best_grasp", None),
                 "executor": (None, "/grasp_run/start")}
        for name, node in self.nodes.items():
            t0 = time.monotonic()
            node.start()
            topic, service = ready[name]
            wait_ready(node, self.ros, topic, service, timeout_s=180.0)
            print(f"  started {name:<10} pid {node.pid}  ({time.monotonic() - t0:.1f} s, "
                  f"log {node.log_path})")

    def stop(self) -> list[str]:
        from grasp_run.processes import group_members

        if self.ros is not None:
            self.ros.shutdown()
        left = []
        for name, node in reversed(list(self.nodes.items())):
            if node.proc is None:  # never started
                continue
            node.stop()
            if group_members(node.pgid):
                left.append(name)
        return left

    def pick_once(self, round_no: int) -> tuple[bool, str]:
        from grasp_interfaces.msg import BestGrasp, SimObjects
        from grasp_interfaces.srv import RemoveObject
        from grasp_run.probe import latched_qos
        from rosgraph_msgs.msg import Clock
        from std_srvs.srv import Trigger

        ros = self.ros
        before = ros.wait_for_message(SimObjects, "/sim/objects", 20.0, latched_qos())
        if not before.objects:
            return True, "table is clear"
        # Only a grasp computed from a cloud taken after this round began counts.
        now = ros.wait_for_message(Clock, "/clock", 20.0)
        t_ref = stamp_ns(now.clock)
        grasp = ros.wait_for_message(BestGrasp, "/best_grasp", 120.0, latched_qos(),
                                     predicate=lambda m: stamp_ns(m.pose.header.stamp) > t_ref)
        print(f"round {round_no}: {len(before.objects)} objects on the table; "
              f"best grasp score {grasp.score:.3f} of {len(grasp.candidates)} candidates")
        t0 = time.monotonic()
        result = ros.call(Trigger, "/grasp_run/start", timeout_s=600.0)
        print(f"  /grasp_run/start -> success={result.success} "
              f"({time.monotonic() - t0:.1f} s)\n    " + result.message.replace("\n", "\n    "))
        self._draw(round_no)
        if not result.success:
            return False, "the executor did not complete the grasp"
        z0 = object_heights(before)
        lifted = self._lifted(z0)
        time.sleep(HOLD_S)
        held = self._lifted(z0)
        if not lifted or lifted != held:
            return False, (f"ground truth: nothing lifted >= {LIFT_MIN_M * 100:.0f} cm and held "
                           f"{HOLD_S:.0f} s (lifted: {sorted(lifted)}, held: {sorted(held)})")
        name = sorted(held)[0]
        print(f"  ground truth: {name} lifted and held {HOLD_S:.0f} s")
        ros.call(RemoveObject, "/sim/remove_object", RemoveObject.Request(name=name), 30.0)
        reset = ros.call(Trigger, "/grasp_run/reset", timeout_s=300.0)
        if not reset.success:
            return False, f"/grasp_run/reset failed: {reset.message}"
        return True, f"picked {name}"

    def _draw(self, round_no: int) -> None:
        """Pictures of what the executor just screened, from its saved snapshot."""
        from grasp_run.run_pictures import render_run_pictures
        from grasp_run.snapshot_file import load_snapshot

        saved = sorted((self.out_dir / "snapshots").glob("snapshot_*.npz"),
                       key=lambda p: p.stat().st_mtime)
        if not saved:
            print("  (no snapshot saved by the executor: no pictures)")
            return
        snap, decisions = load_snapshot(saved[-1])
        for path in render_run_pictures(snap, decisions, self.out_dir, f"round{round_no}"):
            print(f"  picture: {path}")
        print(f"  snapshot: {saved[-1]} (replay: python scripts/replay_snapshot.py FILE)")

    def _lifted(self, z0: dict[str, float]) -> set[str]:
        from grasp_interfaces.msg import SimObjects
        from grasp_run.probe import latched_qos

        now = self.ros.wait_for_message(SimObjects, "/sim/objects", 20.0, latched_qos())
        return {name for name, z in object_heights(now).items()
                if name in z0 and z - z0[name] >= LIFT_MIN_M}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="pick_place", help="worlds/<name>.yaml or 'clutter'")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--objects", type=int, default=None, help="object count (clutter)")
    parser.add_argument("--gui", action="store_true", help="pybullet GUI window")
    parser.add_argument("--out", type=Path, default=None, help="output folder (logs)")
    parser.add_argument("--checkpoint", default=None,
                        help="GraspNet weights for the detector (default: its params file)")
    parser.add_argument("--random-weights", action="store_true",
                        help="smoke test of the orchestration only: the detector runs on "
                             "random weights, so its grasps are meaningless")
    args = parser.parse_args()
    missing = missing_parts()
    if missing:
        print("demo: the pick pipeline is not complete yet; missing:")
        for what in missing:
            print(f"  - {what}")
        return 1

    out_dir = (args.out or REPO_ROOT / "out" / f"demo-{datetime.now():%Y%m%d-%H%M%S}").resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    args.out = out_dir
    demo = Demo(args, out_dir)
    picked, ok, why = 0, False, ""
    try:
        demo.start()
        for round_no in range(1, 50):
            ok, why = demo.pick_once(round_no)
            if not ok or why == "table is clear":
                break
            picked += 1
    except Exception as e:  # a node died or timed out: say which, with its log
        ok, why = False, f"{type(e).__name__}: {e}"
    finally:
        left = demo.stop()
    print(f"demo: picked {picked} object(s); " + ("table clear" if ok else f"stopped: {why}"))
    print(f"demo: logs in {out_dir}")
    if left:
        print(f"demo: WARNING processes left behind by {left}")
    return 0 if ok and not left else 1


if __name__ == "__main__":
    sys.exit(main())
