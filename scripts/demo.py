"""The main job: start panda_sim, the detector and the executor, and pick every object.

Run it through scripts/demo.sh (which runs setup first). Until every node exists this
script says plainly which parts of the pick pipeline are still missing and exits 1.
"""

import argparse
import importlib.util
import sys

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


def missing_parts() -> list[str]:
    return [what for module, what in PARTS.items() if not module_exists(module)]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="pick_place")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--objects", type=int, default=None, help="object count (clutter)")
    parser.add_argument("--gui", action="store_true")
    parser.parse_args()
    missing = missing_parts()
    if missing:
        print("demo: the pick pipeline is not complete yet; missing:")
        for what in missing:
            print(f"  - {what}")
        return 1
    print("demo: all parts exist, but the orchestration is not written yet")
    return 1


if __name__ == "__main__":
    sys.exit(main())
