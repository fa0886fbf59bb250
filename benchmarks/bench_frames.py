"""TF against forward kinematics for the cloud's pose, side by side in one process (medians).

Run: ``python benchmarks/bench_frames.py [--cycles 5] [--screenings 20]``.

Feeds a TfBuffer with what the sim publishes (its URDF's static links once, the moving links
at every joint-state stamp of a 60 Hz, 10 s history), then, alternating the two sources:
- the pose lookup alone (TfBuffer.lookup of the camera frame at a stamp between samples vs
  PandaKinematics.camera_pose of the joint state there);
- a detector cycle: pose + GraspPipeline.process on a synthetic table scene (shipped weights);
- an executor screening: take_snapshot (cloud into world) + Planner.select_candidate.
Prints each median and the TF / FK ratio.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from grasp_harness import scenes  # noqa: E402
from grasp_run.grasp_pose import GraspCandidateIn  # noqa: E402
from grasp_run.params import ExecutorParams  # noqa: E402
from grasp_run.screening import Planner  # noqa: E402
from grasp_run.snapshot import StampedBuffer, TfFrames, take_snapshot  # noqa: E402
from graspnet_ros.detector_params import DetectorParams  # noqa: E402
from graspnet_ros.pipeline import GraspPipeline  # noqa: E402
from graspnet_ros.weights import build_detector  # noqa: E402
from panda_description import ALL_JOINTS, CAMERA_FRAME, PandaKinematics, load_robot_config  # noqa: E402
from panda_description.urdf import robot_description  # noqa: E402
from panda_sim.robot_tf import RobotTf  # noqa: E402
from ros_common.cloud import xyz_to_cloud  # noqa: E402
from ros_common.joint_states import JointHistory  # noqa: E402
from ros_common.tf_buffer import TfBuffer  # noqa: E402
from ros_common.transforms import invert_transform, transform_points  # noqa: E402

RATE_HZ, HISTORY_S = 60, 10.0
PERIOD_NS = 1_000_000_000 // RATE_HZ


def fed_sources(q_obs: np.ndarray) -> tuple[TfBuffer, JointHistory, list[int]]:
    """A TF buffer and a joint history with the same 10 s of a slowly moving arm."""
    tf, joints = TfBuffer(cache_s=HISTORY_S), JointHistory(horizon_s=HISTORY_S)
    robot = RobotTf(robot_description())
    for link in robot.static():
        tf.set_transform(link.parent, link.child, link.matrix(), 0, static=True)
    stamps = [(k + 1) * PERIOD_NS for k in range(int(RATE_HZ * HISTORY_S))]
    for k, stamp in enumerate(stamps):
        q = np.concatenate([q_obs + 0.02 * np.sin(0.01 * k), [0.04, 0.04]])
        joints.add(ALL_JOINTS, q, stamp)
        for link in robot.moving(ALL_JOINTS, q):
            tf.set_transform(link.parent, link.child, link.matrix(), stamp)
    return tf, joints, stamps


def median_ms(samples: list[float]) -> float:
    return statistics.median(samples) * 1e3


def report(what: str, tf_s: list[float], fk_s: list[float], unit: str = "ms") -> None:
    scale = 1e3 if unit == "us" else 1.0
    tf_m, fk_m = median_ms(tf_s) * scale, median_ms(fk_s) * scale
    print(f"{what:<34} TF {tf_m:9.3f} {unit}   FK {fk_m:9.3f} {unit}   TF/FK {tf_m / fk_m:6.3f}")


def bench_lookup(tf, joints, kin, stamps, n: int) -> None:
    tf_s, fk_s = [], []
    for k in range(n):
        stamp = stamps[len(stamps) // 2 + k % 100] + PERIOD_NS // 2   # between two samples
        t0 = time.perf_counter()
        tf.lookup("world", CAMERA_FRAME, stamp)
        t1 = time.perf_counter()
        kin.camera_pose(joints.lookup(stamp, 0.02).q[:7])
        t2 = time.perf_counter()
        tf_s.append(t1 - t0)
        fk_s.append(t2 - t1)
    report("camera pose at a stamp", tf_s, fk_s, unit="us")


def bench_detector(tf, joints, kin, stamps, cycles: int) -> None:
    detector = build_detector(DetectorParams(device="cpu"), print, print)
    pipeline = GraspPipeline(DetectorParams(device="cpu"), detector)
    stamp = stamps[-10]
    T_wc = kin.camera_pose(joints.lookup(stamp, 0.0).q[:7])
    cam = transform_points(scenes.seed_scene(), invert_transform(T_wc))
    tf_s, fk_s = [], []
    for _ in range(cycles):
        for mode, out in (("tf", tf_s), ("fk", fk_s)):
            t0 = time.perf_counter()
            pose = (tf.lookup("world", CAMERA_FRAME, stamp) if mode == "tf"
                    else kin.camera_pose(joints.lookup(stamp, 0.0).q[:7]))
            pipeline.process(cam, len(cam), pose, pose)
            out.append(time.perf_counter() - t0)
    report("detector cycle (pose + pipeline)", tf_s, fk_s)


def bench_screening(tf, joints, kin, stamps, n: int) -> None:
    planner = Planner(ExecutorParams())
    stamp = stamps[-10]
    T_wc = kin.camera_pose(joints.lookup(stamp, 0.0).q[:7])
    cloud = xyz_to_cloud(transform_points(scenes.seed_scene(), invert_transform(T_wc)), CAMERA_FRAME)
    clouds = StampedBuffer(4)
    clouds.add(stamp, cloud)
    cube = scenes.CUBE50   # a feasible top grasp: screening plans all three motions
    t = np.array([*cube["center"], scenes.TABLE_Z + cube["size"][2]])
    candidate = GraspCandidateIn(scenes.top_grasp_R(), t, 0.02, 0.05, 1.0)
    frames = TfFrames(tf, "world")
    tf_s, fk_s = [], []
    for _ in range(n):
        for source, out in ((frames, tf_s), (None, fk_s)):
            t0 = time.perf_counter()
            snap = take_snapshot([candidate], stamp, clouds, joints, kin, 0.0015, source)
            planner.select_candidate(snap)
            out.append(time.perf_counter() - t0)
    report("executor screening (snapshot + plan)", tf_s, fk_s)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lookups", type=int, default=2000)
    ap.add_argument("--cycles", type=int, default=5, help="detector cycles per source")
    ap.add_argument("--screenings", type=int, default=20, help="screenings per source")
    args = ap.parse_args()
    config = load_robot_config()
    kin = PandaKinematics(config)
    tf, joints, stamps = fed_sources(config.observation_q)
    bench_lookup(tf, joints, kin, stamps, args.lookups)
    bench_screening(tf, joints, kin, stamps, args.screenings)
    bench_detector(tf, joints, kin, stamps, args.cycles)
    return 0


if __name__ == "__main__":
    sys.exit(main())
