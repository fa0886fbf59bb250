"""The detector's whole cycle on a sim camera cloud, offline, per stage (medians).

Run: ``python benchmarks/bench_cycle.py [--cycles 9] [--threads 2] [--json F]``.

Renders the `pick_place` world from the observation pose (640x480, depth noise on, as the
sim publishes it), packs it into a PointCloud2, then times what the detector node does with
each cloud: the byte-order check and conversion ("read"), then GraspPipeline.process (range
check, world crop, table check, camera-frame points, voxel grid and sampling, network,
collision filter, NMS). Prints the median of each stage and of the whole cycle, the number
of points at each step, and a digest of the grasps so that two code versions can be
compared for identical output (run the file from each checkout, alternately: the machine
is shared, compare runs made side by side).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from graspnet_ros.cloud_checks import byte_order_finding  # noqa: E402
from graspnet_ros.detector_params import DetectorParams  # noqa: E402
from graspnet_ros.pipeline import GraspPipeline  # noqa: E402
from graspnet_ros.weights import build_detector  # noqa: E402
from panda_description import CAMERA_FRAME, PandaKinematics, load_robot_config  # noqa: E402
from panda_sim.depth_camera import CameraIntrinsics, DepthCamera, DepthNoise  # noqa: E402
from panda_sim.scene import Scene  # noqa: E402
from panda_sim.world import load_world  # noqa: E402
from ros_common.cloud import cloud_to_xyz_with_count, xyz_in_both_byte_orders, xyz_to_cloud  # noqa: E402
from ros_common.params import load_yaml_params  # noqa: E402


def sim_cloud():
    """(PointCloud2 in the camera frame, camera pose in world) at the observation pose."""
    cfg = load_robot_config()
    scene = Scene(load_world("pick_place"), observation_q=cfg.observation_q)
    try:
        T = PandaKinematics(cfg).camera_pose(scene.joint_state()[0][:7])
        camera = DepthCamera(CameraIntrinsics.from_vfov(), noise=DepthNoise(enabled=True))
        return xyz_to_cloud(camera.capture(scene.client, T), CAMERA_FRAME), T
    finally:
        scene.close()


def one_cycle(msg, T: np.ndarray, pipeline: GraspPipeline) -> tuple[dict[str, float], object]:
    """What DetectorNode._process does with a camera-frame cloud: per-stage ms, result."""
    t0 = time.perf_counter()
    as_flagged, as_swapped = xyz_in_both_byte_orders(msg)
    byte_order_finding(as_flagged, as_swapped, bool(msg.is_bigendian))
    points, n_in = cloud_to_xyz_with_count(msg)
    read_ms = (time.perf_counter() - t0) * 1e3
    res = pipeline.process(points, n_in, T, T)
    stages = {"read": read_ms, **{f"pipeline {k}": v for k, v in res.timings_ms.items()},
              **{f"detector {k}": v for k, v in res.detector_timings_ms.items()}}
    stages["cycle"] = (time.perf_counter() - t0) * 1e3
    return stages, res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=9, help="timed cycles (after 2 warm-up ones)")
    ap.add_argument("--threads", type=int, default=2, help="torch threads")
    ap.add_argument("--json", help="write the medians and the grasp digest here")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    params = load_yaml_params(DetectorParams, REPO_ROOT / "config" / "graspnet_params.yaml")
    pipeline = GraspPipeline(params, build_detector(params, print, print))
    msg, T = sim_cloud()
    for _ in range(2):
        one_cycle(msg, T, pipeline)
    runs, digests = [], set()
    for _ in range(args.cycles):
        stages, res = one_cycle(msg, T, pipeline)
        runs.append(stages)
        digests.add(hashlib.sha256(np.ascontiguousarray(res.grasps).tobytes()).hexdigest()[:16])
    medians = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    print(f"detector cycle on a 640x480 sim cloud, {args.threads} torch thread(s), median of "
          f"{args.cycles}: {res.diagnostic()}")
    for k, v in medians.items():
        print(f"  {k:<24} {v:8.1f} ms")
    print(f"  grasps digest {sorted(digests)} ({len(res.grasps)} grasps, top score "
          f"{res.grasps[0, 0] if len(res.grasps) else float('nan'):.4f})")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "threads": args.threads, "cycles": args.cycles, "median_ms": medians,
            "counts": res.counts, "detector_counts": res.detector_counts,
            "grasps_digest": sorted(digests)}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
