"""The main job: start panda_sim, the detector and the executor, and pick every object.

Run it through scripts/demo.sh (setup first). Each round waits for a /best_grasp computed
from a fresh cloud, calls /grasp_run/start, judges the result by the simulator's ground
truth (lifted >= 5 cm and still held 2 s later), then removes the lifted object and calls
/grasp_run/reset. A round whose screening finds no feasible candidate (the arm did not
move) is screened again on the next fresh detection, up to --detections in all. When the
detector finds no grasp at all, /grasp_run/look shows it the table from each look-around
pose in turn (--looks). Any other failure ends the demo. Exits 0 only when every object
was picked; Ctrl-C stops the nodes, prints the rounds done so far and exits 130.
"""

from __future__ import annotations

import argparse
import importlib.util
import signal
import sys
from datetime import datetime
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
EXIT_INTERRUPTED = 130   # 128 + SIGINT, as a shell reports a Ctrl-C
sys.path.insert(0, str(REPO_ROOT))

PARTS = {
    "panda_sim.sim_node": "the pybullet scene node (panda_sim)",
    "graspnet_ros.grasp_detector": "the grasp network (graspnet_ros)",
    "graspnet_ros.detector_node": "the detector node (graspnet_ros)",
    "grasp_run.executor_node": "the executor node (grasp_run)",
}


def module_exists(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # its parent package is missing
        return False


def indent(text: str) -> str:
    return "    " + text.replace("\n", "\n    ")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="pick_place", help="worlds/<name>.yaml or 'clutter'")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--objects", type=int, default=None, help="object count (clutter)")
    parser.add_argument("--gui", action="store_true", help="pybullet GUI window")
    parser.add_argument("--detections", type=int, default=3,
                        help="fresh detections screened per round before giving up (no feasible "
                             "candidate moves nothing)")
    parser.add_argument("--looks", type=int, default=3,
                        help="look-around poses (config/robot.yaml) tried when the detector finds "
                             "no grasp from the observation pose; 0 = give up there")
    parser.add_argument("--out", type=Path, default=None, help="output folder (logs, pictures)")
    parser.add_argument("--checkpoint", default=None,
                        help="GraspNet weights for the detector (default: its params file)")
    parser.add_argument("--random-weights", action="store_true",
                        help="smoke test of the orchestration only: the detector runs on "
                             "random weights, so its grasps are meaningless")
    parser.add_argument("--domain", type=int, default=None,
                        help="ROS_DOMAIN_ID to run in (default: a free one of 100..199)")
    parser.add_argument("--namespace", default="", help="run every node in this namespace")
    parser.add_argument("--subnet", action="store_true",
                        help="let other machines on the network see the nodes (an RViz elsewhere)")
    parser.add_argument("--view", action="store_true",
                        help="start the browser view (grasp_view.viewer_node) and print its URL")
    parser.add_argument("--view-port", type=int, default=8080,
                        help="its port (a busy one is replaced by the next free one)")
    parser.add_argument("--no-record", action="store_true",
                        help="no MCAP recording of the run (default: <out>/recording)")
    args = parser.parse_args()
    missing = [what for module, what in PARTS.items() if not module_exists(module)]
    if missing:
        print("demo: the pick pipeline is not complete yet; missing:\n" +
              "\n".join(f"  - {what}" for what in missing))
        return 1

    from grasp_harness.pick_stack import PickStack, StackOptions

    out_dir = (args.out or REPO_ROOT / "out" / f"demo-{datetime.now():%Y%m%d-%H%M%S}").resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    opts = StackOptions(world=args.world, seed=args.seed, objects=args.objects, gui=args.gui,
                        checkpoint=args.checkpoint, random_weights=args.random_weights,
                        domain=args.domain, namespace=args.namespace,
                        discovery="SUBNET" if args.subnet else "LOCALHOST",
                        record=not args.no_record, view_port=args.view_port if args.view else None)
    try:
        stack = PickStack(opts, out_dir)
    except (RuntimeError, ValueError) as e:
        print(f"demo: {e}")
        return 1
    print(f"demo: ROS domain {stack.domain}. To watch from another shell (ros2 topic list, "
          f"RViz with config/graspnet.rviz):\n  {join_line(stack.domain, opts.discovery)}")
    picked, ok, why, interrupted = [], False, "", False
    try:
        stack.start()
        if args.view:
            print(f"demo: the live view: open {stack.viewer_url()} in a browser", flush=True)
        for round_no in range(1, 50):
            on_table = stack.objects()
            if not on_table:
                ok = True
                break
            print(f"round {round_no}: {len(on_table)} object(s) on the table")
            att = attempt_round(stack, round_no, args.detections, args.looks)
            if not att.success:
                why = f"round {round_no} failed at {att.stage}"
                break
            print(f"  ground truth: {att.object_name} lifted and held")
            picked.append(att.object_name)
            stack.remove(att.object_name)
            done, message = stack.reset_arm()
            if not done:
                why = f"/grasp_run/reset failed: {message}"
                break
    except KeyboardInterrupt:
        why, interrupted = "interrupted (Ctrl-C)", True
    except Exception as e:  # a node died or timed out: say which, with its log
        why = f"{type(e).__name__}: {e}"
    finally:
        # a second Ctrl-C must not cut the stop short and leave nodes behind
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if interrupted:
            print("demo: Ctrl-C: stopping the nodes", flush=True)
        left = stack.stop()
    print(f"demo: picked {len(picked)} object(s) {picked}; " +
          ("table clear" if ok else f"stopped: {why}"))
    print(f"demo: logs and pictures in {out_dir} (replay a snapshot: "
          f"python scripts/replay_snapshot.py FILE)")
    if stack.recording is not None:
        print(f"demo: recording {stack.recording} (pictures: python scripts/replay_recording.py "
              f"{stack.recording} --pictures DIR; browse: grasp-viewer --recording {stack.recording})")
    if left:
        print(f"demo: WARNING processes left behind by {left}")
    if interrupted:
        return EXIT_INTERRUPTED
    return 0 if ok and not left else 1


def join_line(domain: int, discovery: str) -> str:
    """The shell line that puts a second shell on this run's ROS graph."""
    return (f"export ROS_DOMAIN_ID={domain} ROS_AUTOMATIC_DISCOVERY_RANGE={discovery} && "
            f"source {REPO_ROOT / 'scripts' / 'env.sh'}")


def attempt_round(stack, round_no: int, detections: int, looks: int):
    """One pick, its screening retried on fresh detections (PickStack.pick), told as it goes."""
    def tell(k, att):
        print(f"  /grasp_run/start -> {att.stage} ({att.seconds:.1f} s)\n{indent(att.message)}")
        for path in att.pictures:
            print(f"  {'snapshot' if path.suffix == '.npz' else 'picture'}: {path}")
        if att.stage == "screening" and k < detections:
            print(f"  nothing moved; screening again on a fresh detection ({k + 1} of {detections})")

    return stack.pick(detections, pictures_stem=f"round{round_no}", on_attempt=tell,
                      looks=looks)


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:  # before the nodes started: nothing to stop
        print("demo: interrupted (Ctrl-C) before the nodes started")
        sys.exit(EXIT_INTERRUPTED)
