"""Re-runs the executor's screening offline on a saved snapshot and draws its pictures.

    python scripts/replay_snapshot.py out/demo-.../snapshots/snapshot_<stamp>.npz
    python scripts/replay_snapshot.py FILE --pictures out/replay --params config/grasp_run_params.yaml
    python scripts/replay_snapshot.py FILE --detect [--detector-params F]

Prints the screening report, and whether each candidate's stage matches what the executor
decided when it took the snapshot (free-motion planning is randomised, so a stage that
depends on OMPL can differ between runs). With --detect it also runs today's detector on
the snapshot's cloud and prints the grasps it would publish: a pick that failed on a grasp
the detector no longer gives shows here without the sim. The camera pose is forward
kinematics of the snapshot's start joints: the arm stands still between the cloud it picks
from and the snapshot.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from grasp_harness.run_pictures import render_run_pictures  # noqa: E402
from grasp_run.params import load_params  # noqa: E402
from grasp_run.screening import Planner  # noqa: E402
from grasp_run.snapshot import Snapshot  # noqa: E402
from grasp_run.snapshot_file import decisions_of, load_snapshot  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def detect(snap: Snapshot, params_path: Path) -> None:
    """Print what the detector, with these parameters, finds in the snapshot's cloud."""
    from graspnet_ros.detector_params import DetectorParams
    from graspnet_ros.pipeline import GraspPipeline
    from graspnet_ros.weights import build_detector
    from panda_description import PandaKinematics
    from ros_common.params import load_yaml_params

    params = load_yaml_params(DetectorParams, params_path)
    detector = build_detector(params, print, print)
    cloud = snap.cloud_world[np.isfinite(snap.cloud_world).all(axis=1)]
    T_world_cam = PandaKinematics().camera_pose(snap.q_start)
    res = GraspPipeline(params, detector).process(cloud, len(snap.cloud_world), np.eye(4), T_world_cam)
    print(f"detector: {res.diagnostic()}")
    if not res.ok:
        print(f"  no grasp: {res.reason}")
    for i, g in enumerate(res.grasps):
        print(f"  grasp #{i}: score {g[0]:.3f}, width {g[1] * 1e3:.1f} mm, depth {g[3] * 1e3:.0f} mm, "
              f"at {np.round(g[13:16], 3).tolist()} m, approach {np.round(g[[4, 7, 10]], 2).tolist()}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("snapshot", type=Path)
    parser.add_argument("--params", type=Path, default=None,
                        help="executor parameter file (default config/grasp_run_params.yaml)")
    parser.add_argument("--pictures", type=Path, default=None, help="write the PNGs here")
    parser.add_argument("--detect", action="store_true",
                        help="also run the detector on the snapshot's cloud and print its grasps")
    parser.add_argument("--detector-params", type=Path, default=REPO / "config" / "graspnet_params.yaml",
                        help="detector parameter file for --detect")
    args = parser.parse_args()
    snap, recorded = load_snapshot(args.snapshot)
    result = Planner(load_params(args.params)).select_candidate(snap)
    print(result.report())
    decided = decisions_of(result)
    now = {r["index"]: r["stage"] for r in decided["records"]}
    then = {r["index"]: r["stage"] for r in recorded["records"]}
    differ = {k: (then.get(k), now.get(k)) for k in set(now) | set(then)
              if then.get(k) != now.get(k)}
    print("same decisions as recorded" if not differ else
          "differs from the recording (candidate: recorded -> now): " +
          ", ".join(f"#{k}: {a} -> {b}" for k, (a, b) in sorted(differ.items())))
    if args.pictures:
        for path in render_run_pictures(snap, decided, args.pictures, args.snapshot.stem):
            print(f"picture: {path}")
    if args.detect:
        detect(snap, args.detector_params)
    return 0


if __name__ == "__main__":
    sys.exit(main())
