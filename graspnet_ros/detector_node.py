"""The GraspNet detector node: newest point cloud -> top-K grasps in world -> /best_grasp.

`ros2 run graspnet_ros detector` / `graspnet-detector [--ros-args --params-file
config/graspnet_params.yaml]` / `python -m graspnet_ros.detector_node`.

Data flow:
- `/camera/depth/points` (sensor-data QoS, depth 1) keeps only the newest cloud. With
  `frame_source:=tf` (default) `/tf` and `/tf_static` fill a TfBuffer (ros_common.tf_listener);
  with `frame_source:=fk` `/joint_states` fills a short history (JointHistory). The
  callbacks only store.
- A loop thread at `rate_hz` (wall clock: the compute budget is wall time, whatever the
  sim's real-time factor), outside the SingleThreadedExecutor that serves the callbacks,
  takes the newest cloud and runs one cycle, so joint states keep arriving during
  inference; a cloud that is replaced before a cycle takes it is dropped, never queued.
  A due cycle whose stored cloud is already part of a camera interval old waits for the
  next cloud (graspnet_ros.cloud_pacing), so grasps come from clouds just taken.
- One cycle: PointCloud2 to (N,3) float32 with NaN/Inf dropped, once its byte order is
  checked against its data -> the pose of the cloud's frame (its header's frame_id: the
  camera) in `world_frame` at the cloud's own stamp -> GraspPipeline (working range of the
  camera, crop in world, detector on the camera-frame points, grasps back to world).
  An implausible cloud (graspnet_ros.cloud_checks: a wrong `is_bigendian` flag, too many
  points outside [min_range_m, max_range_m]) is refused: not run, nothing published, so the
  latched /best_grasp keeps the last good grasp; the log names the reason (throttled per
  reason). A crop without the table plane is only warned about.
  The pose, tf: from the TfBuffer, interpolated, waiting briefly for /tf to reach the
  stamp; a lookup the buffer cannot answer skips the cloud and logs the buffer's reason
  (throttled), and the next cloud tries again. fk: forward kinematics of the joint state at
  the stamp (within `joint_state_tolerance_s`), the robot's base standing at world.
- `/best_grasp` (reliable, transient-local, depth 1): top-1 in the top-level fields and all
  top-K in `candidates`, both from the same array; header frame `world_frame`, stamp = the
  cloud's.
  No grasp: nothing is published and the log says why (throttled per reason).
- `/grasp_poses`: DELETEALL then the top-K grippers (graspnet_ros.markers).

Startup refuses invalid parameters (exit 2, naming each) and a missing or incompatible
checkpoint (exit 1, with the load report and what to do); random weights only with the
explicit `allow_random_weights:=true` (tests). Live parameters (`ros2 param set`) apply from
the next cycle.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Sequence

from grasp_interfaces.msg import BestGrasp
from rclpy.node import Node
from sensor_msgs.msg import JointState, PointCloud2
from visualization_msgs.msg import MarkerArray

from graspnet_ros.cloud_checks import byte_order_finding
from graspnet_ros.cloud_pacing import next_due_s, wait_before_running_s
from graspnet_ros.detector_params import DetectorParams
from graspnet_ros.markers import grasp_markers
from graspnet_ros.messages import best_grasp_msg
from graspnet_ros.pipeline import CycleResult, GraspPipeline, cloud_frame_pose
from graspnet_ros.weights import build_detector
from panda_description import CAMERA_FRAME, PandaKinematics
from ros_common import names, qos
from ros_common.cloud import CloudLayoutError, cloud_to_xyz_with_count, xyz_in_both_byte_orders
from ros_common.joint_states import JointHistory
from ros_common.node_main import run_node
from ros_common.params import declare_params
from ros_common.stamps import ns_from_stamp
from ros_common.tf_buffer import TransformError
from ros_common.tf_listener import TfListener, frame_name

NODE_NAME = "graspnet_detector"
WARN_PERIOD_S = 5.0      # throttle of each kind of warning
INPUT_SILENCE_S = 3.0    # no cloud (or fk joint state) for this long [s, wall]: said so
DIAG_PERIOD_S = 5.0      # throttle of the per-cycle diagnostic line
JOINT_WAIT_S = 0.25      # how long a cycle waits for the joint state of its cloud's stamp
TF_WAIT_S = 0.25         # how long a cycle waits for /tf to reach its cloud's stamp
CLOUD_DEPTH = 1          # keep only the newest cloud
JOINT_DEPTH = 100        # joint states arrive at 60 Hz: more than a second of them
INPUT_CHECK_S = 0.25     # a cycle waiting for a cloud checks its inputs this often [s]


class DetectorNode(Node):
    """Callbacks store; a loop thread runs one cycle per period on the newest cloud."""

    def __init__(self, argv: Sequence[str] | None = None):
        super().__init__(NODE_NAME)
        self._warned: dict[str, float] = {}
        self.params = declare_params(self, DetectorParams, argv, on_change=self._on_params)
        detector = build_detector(self.params, self.get_logger().info, self.get_logger().warning)
        self.pipeline = GraspPipeline(self.params, detector)
        self.world_frame = frame_name(self.params.world_frame)
        self.base_frame = frame_name(self.params.base_frame)
        self.use_tf = self.params.frame_source == "tf"
        self._tf_failing = False
        self.tf: TfListener | None = None
        self.kinematics: PandaKinematics | None = None
        self.history: JointHistory | None = None
        if self.use_tf:
            self.tf = TfListener(self)
        else:
            self.kinematics = PandaKinematics()   # used by the loop thread only
            self.history = JointHistory(horizon_s=5.0)
        self._lock = threading.Lock()
        self._cloud_arrived = threading.Condition(self._lock)
        self._latest = None          # (cloud, arrival on the node clock [ns], monotonic [s])
        self._cloud_interval_s: float | None = None   # between the last two clouds' arrivals
        self._dropped = self._cycles = self._published = self._cycles_since_diag = 0
        self._refused = 0
        self._refusing = False       # the last cloud was refused (to log the recovery)
        # Wall time each input last arrived (start: now, so silence counts from startup) and
        # the inputs reported silent (to log their return).
        self._input_wall_s = {"cloud": time.monotonic()}
        if not self.use_tf:
            self._input_wall_s["joint state"] = time.monotonic()
        self._silent: set[str] = set()
        self._last_diag = 0.0
        self.best_pub = self.create_publisher(BestGrasp, names.BEST_GRASP, qos.latched())
        self.marker_pub = self.create_publisher(MarkerArray, names.GRASP_MARKERS, 1)
        if not self.use_tf:
            self.create_subscription(JointState, names.JOINT_STATES, self._on_joints,
                                     qos.best_effort(JOINT_DEPTH))
        self.create_subscription(PointCloud2, names.CLOUD, self._on_cloud,
                                 qos.best_effort(CLOUD_DEPTH))
        self._stop = threading.Event()
        self._loop = threading.Thread(target=self._run_cycles, name="graspnet_cycles",
                                      daemon=True)
        self._loop.start()
        self.get_logger().info(self._ready_line(self.params))

    def _ready_line(self, p: DetectorParams) -> str:
        prior = (f" or {p.min_object_height} m above z = {p.support_z}"
                 if p.min_object_height > 0 else " alone")
        topic = self.resolve_topic_name
        source = (f"{names.TF} + {names.TF_STATIC}" if self.use_tf else
                  f"{topic(names.JOINT_STATES)} (fk, {self.base_frame} at {self.world_frame})")
        return (f"ready: {topic(names.CLOUD)} + {source} -> "
                f"{topic(names.BEST_GRASP)}, {topic(names.GRASP_MARKERS)} at {p.rate_hz} Hz; "
                f"crop x[{p.crop_x_min}, "
                f"{p.crop_x_max}] y[{p.crop_y_min}, {p.crop_y_max}] z[{p.crop_z_min}, "
                f"{p.crop_z_max}] in {self.world_frame}; object seeds: objectness{prior}")

    # -- callbacks: store only ----------------------------------------------------------
    def _on_params(self, params: DetectorParams) -> None:
        """A valid live set: the next cycle reads it (one reference swap)."""
        self.params = params

    def _on_joints(self, msg: JointState) -> None:
        if self.history.add_msg(msg):
            self._input_wall_s["joint state"] = time.monotonic()

    def _on_cloud(self, msg: PointCloud2) -> None:
        arrived_ns = self.get_clock().now().nanoseconds
        now = time.monotonic()
        with self._cloud_arrived:
            self._cloud_interval_s = now - self._input_wall_s["cloud"]
            self._input_wall_s["cloud"] = now
            if self._latest is not None:
                self._dropped += 1
            self._latest = (msg, arrived_ns, now)
            self._cloud_arrived.notify_all()

    # -- logging -------------------------------------------------------------------------
    def warn_throttled(self, key: str, text: str, period_s: float = WARN_PERIOD_S) -> None:
        now = time.monotonic()
        if now - self._warned.get(key, -math.inf) >= period_s:
            self._warned[key] = now
            self.get_logger().warning(text)

    # -- the cycle loop: one cycle on the newest cloud at rate_hz ------------------------
    def _run_cycles(self) -> None:
        """Starts a cycle every 1/rate_hz s of wall time (at once when one overran, never
        in a burst to catch up) on a fresh cloud (_take_cloud), rate_hz read anew each
        cycle. On its own thread, beside a SingleThreadedExecutor for the store-only
        callbacks: rclpy's MultiThreadedExecutor
        spins hot while an entity is ready but its callback group busy (a long timer
        callback, or a callback not yet taken by a worker), and that spin takes the GIL
        from the network: inference went from 1 s to 5-24 s in bench_detector_latency."""
        due = time.monotonic()
        while not self._stop.wait(max(0.0, due - time.monotonic())):
            taken = self._take_cloud(late_s=time.monotonic() - due)
            if taken is None:
                return      # stopping
            msg, arrived_ns, arrived_s = taken
            due = next_due_s(arrived_s, due, time.monotonic(), 1.0 / self.params.rate_hz,
                             self._cloud_interval_s)
            self._cycle(msg, arrived_ns)

    def _take_cloud(self, late_s: float) -> tuple[PointCloud2, int, float] | None:
        """The stored cloud once it is fresh, or late, or at once when the cycle itself is
        late_s behind its due time (cloud_pacing), with its arrival on the node clock [ns]
        and on the monotonic clock [s]; None when the node stops first. Inputs are checked
        meanwhile."""
        while not self._stop.is_set():
            self._check_inputs()
            with self._cloud_arrived:
                wait_s = INPUT_CHECK_S
                if self._latest is not None:
                    msg, arrived_ns, arrived_s = self._latest
                    wait_s = min(wait_s, wait_before_running_s(time.monotonic() - arrived_s,
                                                               self._cloud_interval_s,
                                                               1.0 / self.params.rate_hz, late_s))
                    if wait_s <= 0.0:
                        self._latest = None
                        return msg, arrived_ns, arrived_s
                self._cloud_arrived.wait(wait_s)
        return None

    def stop_cycles(self, timeout_s: float = 5.0) -> None:
        """Ends the cycle loop after the cycle in progress (if any)."""
        self._stop.set()
        if self._loop.is_alive():
            self._loop.join(timeout_s)

    def destroy_node(self) -> None:
        if hasattr(self, "_loop"):
            self.stop_cycles()
        super().destroy_node()

    def _cycle(self, msg: PointCloud2, arrived_ns: int) -> None:
        try:
            self._process(msg, arrived_ns)
        except Exception as e:  # one bad frame must not end the node
            if not self.context.ok():
                return      # shutting down mid-cycle: the publishers are gone
            self.get_logger().error(f"cycle failed on the cloud stamped "
                                    f"{ns_from_stamp(msg.header.stamp) * 1e-9:.3f}: "
                                    f"{type(e).__name__}: {e}")

    def _check_inputs(self) -> None:
        """Says when clouds or (fk) joint states stopped arriving, and when they are back: a
        detector that goes quiet leaves its last BestGrasp latched, which only its age betrays."""
        topics = {"cloud": names.CLOUD, "joint state": names.JOINT_STATES}
        now = time.monotonic()
        for what, last in self._input_wall_s.items():
            topic = self.resolve_topic_name(topics[what])
            quiet = now - last
            if quiet > INPUT_SILENCE_S:
                self._silent.add(what)
                self.warn_throttled(f"silent:{what}", f"no {what} on {topic} for {quiet:.1f} s: is "
                                    f"the camera driver or sim running? Nothing new is published")
            elif what in self._silent:
                self._silent.discard(what)
                self._warned.pop(f"silent:{what}", None)    # a new silence is told at once
                self.get_logger().info(f"{what}s arrive on {topic} again")

    def _known_frame(self, frame: str) -> bool:
        frame = frame.lstrip("/")
        return (frame in (CAMERA_FRAME, self.world_frame, self.base_frame)
                or self.kinematics.model.existFrame(frame))

    def _poses_tf(self, frame: str, stamp_ns: int, params: DetectorParams):
        """(T_world_cloud, T_world_cam) from TF: the cloud's frame is the camera's; None
        (logged, throttled per kind of failure) when the buffer cannot answer."""
        try:
            T = self.tf.wait_lookup(self.world_frame, frame, stamp_ns, TF_WAIT_S,
                                    params.tf_tolerance_s)
        except TransformError as e:
            self._tf_failing = True
            self.warn_throttled(f"tf:{type(e).__name__}", f"skipping the cloud stamped "
                                f"{stamp_ns * 1e-9:.3f} (frame {frame!r}): TF cannot give its "
                                f"pose in {self.world_frame!r}: {e}")
            return None
        if self._tf_failing:
            self._tf_failing = False
            self.get_logger().info(f"TF gives the pose of {frame!r} in {self.world_frame!r} "
                                   f"again: clouds are processed")
        return T, T

    def _poses_fk(self, frame: str, stamp_ns: int, params: DetectorParams):
        """(T_world_cloud, T_world_cam) by FK of the joint state at the cloud's stamp;
        None (logged, throttled) for an unknown frame or no joint state near the stamp."""
        stamp_s = stamp_ns * 1e-9
        if not self._known_frame(frame):
            self.warn_throttled("frame", f"skipping the cloud stamped {stamp_s:.3f}: "
                                f"unknown frame '{frame}' (expected {CAMERA_FRAME})")
            return None
        tol = params.joint_state_tolerance_s
        look = self.history.wait_lookup(stamp_ns, tol, timeout_s=JOINT_WAIT_S)
        if not look.ok:
            self.warn_throttled("joints", f"skipping the cloud stamped {stamp_s:.3f}: no "
                                f"joint state within {tol} s of its stamp ({look.describe()})")
            return None
        world = (self.world_frame, self.base_frame)
        return (cloud_frame_pose(frame, look.q, self.kinematics, world),
                self.kinematics.camera_pose(look.q))

    def _process(self, msg: PointCloud2, arrived_ns: int) -> None:
        self._cycles += 1
        params = self.params
        if params is not self.pipeline.params:
            self.pipeline.use(params)
        taken_ns = self.get_clock().now().nanoseconds
        stamp_ns = ns_from_stamp(msg.header.stamp)
        stamp_s = stamp_ns * 1e-9
        frame = msg.header.frame_id
        t_read = time.perf_counter()
        try:
            as_flagged, as_swapped = xyz_in_both_byte_orders(msg)
            wrong_order = byte_order_finding(as_flagged, as_swapped, bool(msg.is_bigendian))
            if wrong_order is not None:
                self._refuse(stamp_s, wrong_order.key, wrong_order.text)
                return
            points, n_in = cloud_to_xyz_with_count(msg)
        except CloudLayoutError as e:
            self.warn_throttled("layout", f"skipping the cloud stamped {stamp_s:.3f}: "
                                f"unreadable PointCloud2 layout: {e}")
            return
        read_ms = (time.perf_counter() - t_read) * 1e3
        poses = (self._poses_tf if self.use_tf else self._poses_fk)(frame, stamp_ns, params)
        if poses is None:
            return
        T_world_cloud, T_world_cam = poses
        res = self.pipeline.process(points, n_in, T_world_cloud, T_world_cam, stamp_ns)
        res.timings_ms["read"] = read_ms
        for w in res.warnings:
            self.warn_throttled(f"check:{w.key}", f"the cloud stamped {stamp_s:.3f}: {w.text}")
        if res.refused:
            self._refuse(stamp_s, res.reason_key, res.reason)
        else:
            self._plausible(stamp_s)
            self._publish(res, msg, stamp_s)
        self._diagnostic(res, stamp_ns, arrived_ns, taken_ns)

    def _refuse(self, stamp_s: float, key: str, reason: str) -> None:
        """An implausible cloud: nothing is published (the latched /best_grasp stays)."""
        self._refused += 1
        self._refusing = True
        self.warn_throttled(f"refused:{key}", f"cloud stamped {stamp_s:.3f} refused: {reason}; "
                            f"not run, nothing published (/best_grasp keeps the last good one)")

    def _plausible(self, stamp_s: float) -> None:
        if self._refusing:
            self._refusing = False
            self.get_logger().info(f"the cloud stamped {stamp_s:.3f} is plausible: clouds are "
                                   f"processed again ({self._refused} refused so far)")

    def _publish(self, res: CycleResult, msg: PointCloud2, stamp_s: float) -> None:
        if res.ok:
            self.best_pub.publish(best_grasp_msg(res.grasps, msg.header.stamp, self.world_frame))
            if self.marker_pub.get_subscription_count():   # 1460 points: built only when watched
                self.marker_pub.publish(grasp_markers(res.grasps, self.world_frame,
                                                      msg.header.stamp))
            self._published += 1
        else:
            self.warn_throttled(res.reason_key, f"no grasp for the cloud stamped "
                                f"{stamp_s:.3f}: {res.reason}; nothing published")

    def _diagnostic(self, res: CycleResult, stamp_ns: int, arrived_ns: int,
                    taken_ns: int) -> None:
        self._cycles_since_diag += 1
        now = time.monotonic()
        if now - self._last_diag < DIAG_PERIOD_S:
            return
        age = self.get_clock().now().nanoseconds - stamp_ns
        with self._lock:
            dropped = self._dropped
        self.get_logger().info(
            f"cycle {self._cycles}: {res.diagnostic()}; cloud age: arrived "
            f"{(arrived_ns - stamp_ns) * 1e-9:.2f} s, taken {(taken_ns - stamp_ns) * 1e-9:.2f} s, "
            f"done {age * 1e-9:.2f} s (node clock); "
            f"published {self._published}, refused {self._refused}, superseded clouds {dropped} "
            f"({self._cycles_since_diag} cycles since the last line)")
        self._last_diag = now
        self._cycles_since_diag = 0


def main(argv: list[str] | None = None) -> int:
    return run_node(DetectorNode, argv, name=NODE_NAME)


if __name__ == "__main__":
    sys.exit(main())
