"""Detector latency and steadiness: cloud stamp -> BestGrasp publication, at rate_hz.

    python benchmarks/bench_detector_latency.py [--duration 60] [--num-point 20000]
        [--rate 1.0] [--cloud-rate 5.0] [--device auto] [--checkpoint PATH] [--json OUT]
    python benchmarks/bench_detector_latency.py --stack [--picking] [--world pick_place] ...

What runs, --stack: the whole stack as the demo runs it (grasp_harness.PickStack: panda_sim
rendering its camera at the rate config/sim_params.yaml sets, the detector with the shipped
weights unless --checkpoint, the executor), all on sim time at real-time factor 1. Latency
is wall time from the moment the sim's /clock passed the cloud's stamp (the bench keeps a
wall-time record of /clock) to the BestGrasp's arrival: it includes rendering, transport
and the wait for a detector cycle. With --picking the bench also picks without pause
(attempt, then a scene and arm reset), so the executor's planning and the sim's motion
share the cores with the detector, as in the demo; the CPU each node used is reported.

What runs by default: the real detector node (its own process group, config/graspnet_params.yaml,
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

Targets (2 CPU cores): p95 latency <= 0.75 s at 1 Hz with the sim and the executor running
(--stack); the node holds rate_hz; 5 minutes (--duration 300) without growing memory.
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

from grasp_harness.processes import (  # noqa: E402
    NodeProcess,
    claim_domain_id,
    cpu_seconds,
    group_members,
    ros_environment,
    wait_until,
)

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


class FeederSource:
    """The detector alone, fed by this process with a ray-cast cloud and joint states."""

    def __init__(self, args, log_dir: Path):
        import rclpy
        from grasp_interfaces.msg import BestGrasp
        from rclpy.executors import MultiThreadedExecutor
        from sensor_msgs.msg import JointState, PointCloud2

        from panda_description import ALL_JOINTS, PandaKinematics, load_robot_config
        from ros_common.cloud import xyz_to_cloud
        from ros_common.qos import latched

        self.args = args
        domain, self._lock = claim_domain_id()
        os.environ.update(ros_environment(domain))
        if args.shm_segment_mb:
            profile = log_dir / "fastdds_shm.xml"
            profile.write_text(FASTDDS_SHM_PROFILE.format(size=args.shm_segment_mb << 20))
            os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
        self.q = np.concatenate([load_robot_config().observation_q, [0.04, 0.04]])
        cam = ray_cast_cloud(PandaKinematics().camera_pose(self.q))
        self.cloud_msg = xyz_to_cloud(cam, "camera_optical_frame", organized=(480, 640))
        self.cloud_info = {"cloud_points": int(cam.shape[0]),
                           "cloud_finite_points": int(np.isfinite(cam).all(axis=1).sum()),
                           "cloud_rate_hz": args.cloud_rate}
        ros_args = ["--ros-args", "--params-file", str(REPO_ROOT / "config/graspnet_params.yaml"),
                    *detector_overrides(args),
                    # This feeder publishes joint states, not TF: the camera pose by forward
                    # kinematics (bench_frames.py compares the two sources side by side).
                    "-p", "frame_source:=fk"]
        if not args.checkpoint:
            ros_args += ["-p", "allow_random_weights:=true"]
        self.detector = NodeProcess("detector", ["-m", "graspnet_ros.detector_node", *ros_args],
                                    log_dir / "detector.log", dict(os.environ))
        self.others: dict[str, NodeProcess] = {}
        self.received: list[tuple[float, int]] = []   # (wall receive s, stamp ns)
        self._stop = threading.Event()
        self._feeders: list[threading.Thread] = []
        self._joint_stamp = None
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.probe = rclpy.create_node("bench_detector_latency", context=self.ctx)
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.ctx)
        self.executor.add_node(self.probe)
        threading.Thread(target=self.executor.spin, daemon=True).start()
        self.probe.create_subscription(BestGrasp, "/best_grasp", self._on_best, latched())
        self.joint_msg = JointState(name=list(ALL_JOINTS), position=[float(v) for v in self.q])
        self.joint_pub = self.probe.create_publisher(JointState, "/joint_states", 10)
        self.cloud_pub = self.probe.create_publisher(PointCloud2, "/camera/depth/points", 1)

    def _on_best(self, msg) -> None:
        self.received.append((time.time(), ns_of(msg.pose.header.stamp)))

    def start(self) -> None:
        self.detector.start()
        if not wait_until(lambda: not self.detector.running() or "ready: " in self.detector.log_tail(20),
                          self.args.startup_timeout):
            raise RuntimeError(f"detector not ready:\n{self.detector.log_tail()}")
        if not self.detector.running():
            raise RuntimeError(f"detector exited {self.detector.proc.returncode}:\n{self.detector.log_tail()}")
        self._feeders = [threading.Thread(target=feed, daemon=True)
                         for feed in (self._feed_joints, self._feed_clouds)]
        for t in self._feeders:
            t.start()

    def _feed_joints(self) -> None:
        while not self._stop.is_set():
            self.joint_msg.header.stamp = self.probe.get_clock().now().to_msg()
            self.joint_pub.publish(self.joint_msg)
            self._joint_stamp = self.joint_msg.header.stamp
            self._stop.wait(1.0 / 60.0)

    def _feed_clouds(self) -> None:
        # Each cloud is stamped with a joint state just published, as panda_sim does.
        while not self._stop.is_set():
            if self._joint_stamp is not None:
                self.cloud_msg.header.stamp = self._joint_stamp
                self.cloud_pub.publish(self.cloud_msg)
            self._stop.wait(1.0 / self.args.cloud_rate)

    def latencies(self, since_wall: float) -> list[tuple[float, float]]:
        """(receive wall time, latency s): the feeder stamps clouds with the wall clock."""
        return [(t, t - s * 1e-9) for t, s in self.received if t >= since_wall]

    def stop(self) -> dict[str, list[int]]:
        self._stop.set()
        for t in self._feeders:   # none may be inside publish() when rclpy shuts down
            t.join(timeout=2.0)
        self.detector.stop()
        left = {"detector": group_members(self.detector.pgid)}
        self.executor.shutdown(timeout_sec=2.0)
        self.probe.destroy_node()
        import rclpy
        rclpy.shutdown(context=self.ctx)
        return {k: v for k, v in left.items() if v}


class StackSource:
    """The demo's three nodes (PickStack) on sim time; optionally picking all the while."""

    def __init__(self, args, log_dir: Path):
        from grasp_harness.pick_stack import PickStack, StackOptions

        self.args = args
        opts = StackOptions(world=args.world, checkpoint=args.checkpoint or None, record=False,
                            detector_params=tuple(detector_overrides(args)[1::2]))
        self.stack = PickStack(opts, log_dir)
        self.detector = self.stack.nodes["detector"]
        self.others = {n: p for n, p in self.stack.nodes.items() if n != "detector"}
        self.cloud_info = {"world": args.world, "picking": args.picking,
                           "camera": "panda_sim (config/sim_params.yaml)"}
        self.received: list[tuple[float, int]] = []
        self.clock: list[tuple[float, int]] = []      # (wall receive s, sim time ns)
        self.attempts: list[tuple[bool, str]] = []
        self._stop = threading.Event()

    def start(self) -> None:
        from grasp_interfaces.msg import BestGrasp
        from rosgraph_msgs.msg import Clock

        from ros_common import names
        from ros_common.qos import best_effort, latched

        self.stack.start(say=lambda line: print(line, file=sys.stderr))
        node = self.stack.ros.node
        node.create_subscription(Clock, names.CLOCK, lambda m: self.clock.append(
            (time.time(), ns_of(m.clock))), best_effort(10))
        node.create_subscription(BestGrasp, names.BEST_GRASP, lambda m: self.received.append(
            (time.time(), ns_of(m.pose.header.stamp))), latched())
        if self.args.picking:
            threading.Thread(target=self._pick_forever, daemon=True).start()

    def _pick_forever(self) -> None:
        while not self._stop.is_set():
            try:
                att = self.stack.attempt(looks=0)
                self.attempts.append((att.success, att.stage))
                self.stack.reset_scene(self.args.world)
                self.stack.reset_arm()
            except Exception as e:  # noqa: BLE001  (the stack is being stopped)
                if not self._stop.is_set():
                    self.attempts.append((False, f"error: {e}"))
                return

    def latencies(self, since_wall: float) -> list[tuple[float, float]]:
        """(receive wall time, latency s): latency from the wall time at which the sim's
        /clock first reached the grasp's (its cloud's) stamp."""
        if not self.clock:
            return []
        wall, sim = (np.array(v) for v in zip(*self.clock))
        out = []
        for t, stamp in self.received:
            k = int(np.searchsorted(sim, stamp))
            if t >= since_wall and k < len(sim):
                out.append((t, t - wall[k]))
        return out

    def stop(self) -> dict[str, list[str]]:
        self._stop.set()
        return {name: ["left"] for name in self.stack.stop()}


def ns_of(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def detector_overrides(args) -> list[str]:
    """-p name:=value pairs over config/graspnet_params.yaml."""
    pairs = [f"num_point:={args.num_point}", f"rate_hz:={args.rate}", f"device:={args.device}"]
    if args.torch_threads is not None:
        pairs.append(f"torch_threads:={args.torch_threads}")
    if args.checkpoint:
        pairs.append(f"checkpoint_path:={args.checkpoint}")
    return [a for p in pairs for a in ("-p", p)]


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
    ap.add_argument("--checkpoint", default="",
                    help="weights; default: random weights (--stack: the shipped weights)")
    ap.add_argument("--json", default="", help="also write the summary here")
    ap.add_argument("--startup-timeout", type=float, default=180.0)
    ap.add_argument("--shm-segment-mb", type=int, default=0,
                    help="give Fast DDS (feeder and node) a shared-memory transport with "
                         "segments this large; 0 = the default transports")
    ap.add_argument("--stack", action="store_true",
                    help="sim + detector + executor instead of the feeder (clouds from the sim)")
    ap.add_argument("--picking", action="store_true", help="--stack: pick without pause meanwhile")
    ap.add_argument("--world", default="pick_place", help="--stack: the sim's world")
    args = ap.parse_args()

    log_dir = Path(tempfile.mkdtemp(prefix="bench_detector_"))
    source = (StackSource if args.stack else FeederSource)(args, log_dir)
    rss: list[tuple[float, float]] = []
    summary: dict = {}
    try:
        t_start = time.monotonic()
        source.start()
        startup_s = time.monotonic() - t_start
        node = source.detector
        t0 = time.time()
        end = t0 + args.warmup + args.duration
        cpu0 = {}
        while time.time() < end and node.running():
            r = rss_mb(node.pid)
            if r is not None:
                rss.append((time.time() - t0, r))
            if not cpu0 and time.time() - t0 >= args.warmup:
                cpu0 = cpu_by_process(node, source)
            time.sleep(1.0)
        cpu1 = cpu_by_process(node, source)
        cpu = {n: round((cpu1[n] - cpu0[n]) / args.duration, 2)
               for n in cpu1 if cpu0.get(n) is not None and cpu1[n] is not None}
        summary = summarise(args, source, node, rss, t0, startup_s)
        summary["cpu_cores_used"] = cpu
        if args.stack:
            summary["pick_attempts"] = {"n": len(source.attempts),
                                        "picked": sum(ok for ok, _ in source.attempts),
                                        "stages": sorted({s for _, s in source.attempts})}
    finally:
        left = source.stop()
    summary["processes_left"] = left
    text = json.dumps(summary, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0 if summary.get("node_alive_at_end") and not left else 1


def cpu_by_process(node, source) -> dict[str, float | None]:
    """CPU seconds so far of the detector, the other nodes and this measuring process (its
    probe shares the cores too: it is counted so that its share is known)."""
    cpu = {n: cpu_seconds(p.pid) for n, p in {"detector": node, **source.others}.items()}
    cpu["this_benchmark"] = cpu_seconds(os.getpid())
    return cpu


def summarise(args, source, node, rss, t0: float, startup_s: float) -> dict:
    measured = source.latencies(t0 + args.warmup)
    lat = [d for _, d in measured]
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
        "source": "stack" if args.stack else "feeder",
        "node_alive_at_end": node.running(),
        "device": dev.group(1) if dev else "?",
        "cpu_count": os.cpu_count(),
        "weights": args.checkpoint or ("shipped (config)" if args.stack
                                       else "random (allow_random_weights)"),
        "fastdds_shm_segment_mb": args.shm_segment_mb or "default transports",
        "torch_threads": args.torch_threads if args.torch_threads is not None else "config",
        "num_point": args.num_point, "rate_hz": args.rate, **source.cloud_info,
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
    summary["targets"] = {"p95_latency_le_0.75s": bool(summary["latency_s"]["p95"] <= 0.75),
                          "holds_rate": bool(rate >= 0.95 * args.rate)}
    return summary


if __name__ == "__main__":
    sys.exit(main())
