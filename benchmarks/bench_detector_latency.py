"""Detector latency and steadiness: cloud stamp -> BestGrasp publication, at rate_hz.

    python benchmarks/bench_detector_latency.py [--duration 60] [--num-point 20000]
        [--rate 1.0] [--cloud-rate 5.0] [--device auto] [--checkpoint PATH] [--json OUT]

What runs: the real detector node (its own process group, config/graspnet_params.yaml,
`use_sim_time` false) fed by this script with a 640x480 organized cloud (307 200 points)
ray-cast from the observation pose with the sim's camera intrinsics (vfov 58 deg) onto
a table at z = 0.20 with three boxes, and joint states at 60 Hz. Each cloud is stamped
with the stamp of a joint state just published, as panda_sim does. Without --checkpoint the
node runs on random weights (allow_random_weights): the network's cost does not depend on
its weights, but the number of collision-free candidates does, so collision/NMS times are
indicative only.

How latency is measured: wall clock. The feeder stamps clouds with the system clock and the
node runs without sim time, so latency = (wall time this script receives the BestGrasp)
- (its header stamp, which is the source cloud's stamp). It includes: the cloud's age when
the node's timer takes it (clouds arrive at --cloud-rate, the node takes the newest one at
each tick, so up to 1/cloud-rate), transport, conversion, FK, crop, inference, collision
filter, NMS, message building and delivery. Sim time is not used because with a real-time
factor != 1 a stamp difference in sim seconds says nothing about compute time.

Also reported: achieved publication rate and intervals (falling behind = rate below
rate_hz; the node never queues stale clouds, so it cannot build a backlog), the node's
per-cycle inference time (from its diagnostic log), and its resident memory over time
(growth = slope of VmRSS after warm-up).

Targets (issue 5, 2 CPU cores): p95 latency <= 1.5 s; holds 1 Hz for 5 minutes
(--duration 300) without falling behind or growing memory.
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
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from grasp_harness.processes import NodeProcess, claim_domain_id, group_members, ros_environment, wait_until  # noqa: E402

FX = FY = (480 / 2.0) / np.tan(np.radians(58.0) / 2.0)
CX, CY = 319.5, 239.5
BOXES = [((0.36, -0.06, 0.20), (0.42, 0.00, 0.26)),      # (min corner, max corner) in world
         ((0.45, 0.04, 0.20), (0.50, 0.12, 0.23)),
         ((0.30, 0.06, 0.20), (0.34, 0.10, 0.32))]
TABLE = ((0.0, -0.45), (0.9, 0.45), 0.20)                  # x/y extent, top z


# With Fast DDS's default transports a best-effort 3.7 MB cloud is mostly lost on the way
# (measured here: 30 of 123 received at 5 Hz; reliable: 91). A shared-memory transport with
# segments larger than a cloud, on the publisher's side, brings best-effort to 90 of 123.
FASTDDS_SHM_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_large</transport_id>
      <type>SHM</type>
      <segment_size>{size}</segment_size>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="large_shm" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>shm_large</transport_id></userTransports>
      <useBuiltinTransports>true</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""


def ray_cast_cloud(T_wc: np.ndarray, width: int = 640, height: int = 480) -> np.ndarray:
    """(H*W, 3) camera-frame points of the scene, NaN where a ray hits nothing in range."""
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    d_cam = np.stack([(u - CX) / FX, (v - CY) / FY, np.ones_like(u, float)], -1).reshape(-1, 3)
    R, o = T_wc[:3, :3], T_wc[:3, 3]
    d = d_cam @ R.T                                   # world direction; t = camera-frame z
    best = np.full(len(d), np.inf)
    (x0, y0), (x1, y1), zt = TABLE
    for z_plane, bounded in ((zt, True), (0.0, False)):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (z_plane - o[2]) / d[:, 2]
        p = o + t[:, None] * d
        ok = t > 0
        if bounded:
            ok &= (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
        best = np.where(ok & (t < best), t, best)
    for lo, hi in BOXES:
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = (np.asarray(lo) - o) / d
            t1 = (np.asarray(hi) - o) / d
        tn = np.nanmax(np.minimum(t0, t1), axis=1)
        tf = np.nanmin(np.maximum(t0, t1), axis=1)
        hit = (tn <= tf) & (tn > 0)
        best = np.where(hit & (tn < best), tn, best)
    best[(best < 0.10) | (best > 2.0)] = np.nan
    return (d_cam * best[:, None]).astype(np.float32)


def percentile(xs, q) -> float:
    return float(np.percentile(np.asarray(xs, float), q)) if len(xs) else float("nan")


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="measured seconds (after warm-up)")
    ap.add_argument("--warmup", type=float, default=15.0, help="seconds discarded at the start")
    ap.add_argument("--num-point", type=int, default=20000)
    ap.add_argument("--rate", type=float, default=1.0, help="detector rate_hz")
    ap.add_argument("--cloud-rate", type=float, default=5.0, help="clouds per second fed")
    ap.add_argument("--device", default="auto")
    ap.add_argument("--torch-threads", type=int, default=None,
                    help="override the node's torch_threads (default: the config file's)")
    ap.add_argument("--checkpoint", default="", help="weights; default: random weights")
    ap.add_argument("--json", default="", help="also write the summary here")
    ap.add_argument("--startup-timeout", type=float, default=180.0)
    ap.add_argument("--shm-segment-mb", type=int, default=0,
                    help="give Fast DDS (feeder and node) a shared-memory transport with "
                         "segments this large; 0 = the default transports")
    args = ap.parse_args()

    domain, _lock = claim_domain_id()
    os.environ.update(ros_environment(domain))
    log_dir = Path(tempfile.mkdtemp(prefix="bench_detector_"))
    if args.shm_segment_mb:
        profile = log_dir / "fastdds_shm.xml"
        profile.write_text(FASTDDS_SHM_PROFILE.format(size=args.shm_segment_mb << 20))
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)

    import rclpy
    from grasp_interfaces.msg import BestGrasp
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState, PointCloud2

    from panda_description import ALL_JOINTS, PandaKinematics, load_robot_config
    from ros_common.cloud import xyz_to_cloud

    q = np.concatenate([load_robot_config().observation_q, [0.04, 0.04]])
    cam = ray_cast_cloud(PandaKinematics().camera_pose(q))
    cloud_msg = xyz_to_cloud(cam, "camera_optical_frame", organized=(480, 640))
    finite = int(np.isfinite(cam).all(axis=1).sum())

    ros_args = ["--ros-args", "--params-file", str(REPO_ROOT / "config/graspnet_params.yaml"),
                "-p", f"num_point:={args.num_point}", "-p", f"rate_hz:={args.rate}",
                "-p", f"device:={args.device}",
                # This feeder publishes joint states, not TF: the camera pose by forward
                # kinematics (bench_frames.py compares the two sources side by side).
                "-p", "frame_source:=fk"]
    if args.torch_threads is not None:
        ros_args += ["-p", f"torch_threads:={args.torch_threads}"]
    if args.checkpoint:
        ros_args += ["-p", f"checkpoint_path:={args.checkpoint}"]
    else:
        ros_args += ["-p", "allow_random_weights:=true"]
    node = NodeProcess("detector", ["-m", "graspnet_ros.detector_node", *ros_args],
                       log_dir / "detector.log", dict(os.environ)).start()

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    probe = rclpy.create_node("bench_detector_latency", context=ctx)
    executor = MultiThreadedExecutor(num_threads=2, context=ctx)
    executor.add_node(probe)
    threading.Thread(target=executor.spin, daemon=True).start()

    received: list[tuple[float, int]] = []   # (wall receive s, stamp ns)

    def on_best(msg) -> None:
        now = time.time()
        received.append((now, msg.pose.header.stamp.sec * 1_000_000_000
                         + msg.pose.header.stamp.nanosec))

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    probe.create_subscription(BestGrasp, "/best_grasp", on_best, latched)
    joint_pub = probe.create_publisher(JointState, "/joint_states", 10)
    cloud_pub = probe.create_publisher(PointCloud2, "/camera/depth/points", 1)

    stop = threading.Event()
    last_joint_stamp = [None]

    def feed_joints() -> None:
        msg = JointState(name=list(ALL_JOINTS), position=[float(v) for v in q])
        while not stop.is_set():
            msg.header.stamp = probe.get_clock().now().to_msg()
            joint_pub.publish(msg)
            last_joint_stamp[0] = msg.header.stamp
            stop.wait(1.0 / 60.0)

    def feed_clouds() -> None:
        while not stop.is_set():
            if last_joint_stamp[0] is not None:
                cloud_msg.header.stamp = last_joint_stamp[0]
                cloud_pub.publish(cloud_msg)
            stop.wait(1.0 / args.cloud_rate)

    rss: list[tuple[float, float]] = []
    summary: dict = {}
    try:
        t_start = time.monotonic()
        if not wait_until(lambda: not node.running() or "ready: " in node.log_tail(20),
                          args.startup_timeout):
            raise RuntimeError(f"detector not ready:\n{node.log_tail()}")
        if not node.running():
            raise RuntimeError(f"detector exited {node.proc.returncode}:\n{node.log_tail()}")
        startup_s = time.monotonic() - t_start
        threads = [threading.Thread(target=f, daemon=True) for f in (feed_joints, feed_clouds)]
        for t in threads:
            t.start()
        t0 = time.time()
        end = t0 + args.warmup + args.duration
        while time.time() < end and node.running():
            r = rss_mb(node.pid)
            if r is not None:
                rss.append((time.time() - t0, r))
            time.sleep(1.0)
        stop.set()
        alive = node.running()
        measured = [(t, s) for t, s in received if t - t0 >= args.warmup]
        lat = [t - s * 1e-9 for t, s in measured]
        times = [t for t, _ in measured]
        intervals = np.diff(times) if len(times) > 1 else np.array([])
        rate = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 else 0.0
        rss_m = [(t, r) for t, r in rss if t >= args.warmup]
        slope = (float(np.polyfit([t for t, _ in rss_m], [r for _, r in rss_m], 1)[0]) * 60.0
                 if len(rss_m) > 2 else float("nan"))
        log = node.log_path.read_text(errors="replace")
        infer = [float(x) for x in re.findall(r"inference (\d+) ms", log)]
        taken = [float(x) for x in re.findall(r"taken (\d+\.\d+) s", log)]
        dev = re.search(r"detector on (\S+):", log)
        summary = {
            "node_alive_at_end": alive,
            "device": dev.group(1) if dev else "?",
            "cpu_count": os.cpu_count(),
            "weights": args.checkpoint or "random (allow_random_weights)",
            "fastdds_shm_segment_mb": args.shm_segment_mb or "default transports",
            "torch_threads": args.torch_threads if args.torch_threads is not None else "config",
            "num_point": args.num_point, "rate_hz": args.rate, "cloud_rate_hz": args.cloud_rate,
            "cloud_points": int(cam.shape[0]), "cloud_finite_points": finite,
            "startup_s": round(startup_s, 1), "warmup_s": args.warmup,
            "measured_s": args.duration, "best_grasps_measured": len(measured),
            "latency_s": {"median": round(percentile(lat, 50), 3),
                          "p95": round(percentile(lat, 95), 3),
                          "max": round(max(lat), 3) if lat else None},
            "achieved_rate_hz": round(rate, 3),
            "interval_s": {"median": round(percentile(intervals, 50), 3),
                           "p95": round(percentile(intervals, 95), 3)},
            "inference_ms_logged_samples": {"n": len(infer),
                                            "median": round(percentile(infer, 50), 0),
                                            "p95": round(percentile(infer, 95), 0)},
            "cloud_age_when_taken_s_logged": {"median": round(percentile(taken, 50), 3),
                                              "max": round(max(taken), 3) if taken else None},
            "rss_mb": {"after_warmup": round(rss_m[0][1], 1) if rss_m else None,
                       "end": round(rss_m[-1][1], 1) if rss_m else None,
                       "max": round(max(r for _, r in rss_m), 1) if rss_m else None,
                       "slope_mb_per_min": round(slope, 2),
                       "every_10s": [round(r, 0) for t, r in rss[::10]]},
            "detector_log": str(node.log_path),
        }
        lat_ok = summary["latency_s"]["p95"] <= 1.5
        rate_ok = rate >= 0.95 * args.rate
        summary["targets"] = {"p95_latency_le_1.5s": bool(lat_ok),
                              "holds_rate": bool(rate_ok)}
    finally:
        stop.set()
        node.stop()
        left = group_members(node.pgid)
        executor.shutdown(timeout_sec=2.0)
        probe.destroy_node()
        rclpy.shutdown(context=ctx)
    summary["processes_left"] = left
    text = json.dumps(summary, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0 if summary.get("node_alive_at_end") and not left else 1


if __name__ == "__main__":
    sys.exit(main())
