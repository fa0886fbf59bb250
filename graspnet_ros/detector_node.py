"""The GraspNet detector node: newest point cloud -> top-K grasps in world -> /best_grasp.

`ros2 run graspnet_ros detector` / `graspnet-detector [--ros-args --params-file
config/graspnet_params.yaml]`.

Data flow (seed §4-1, DESIGN.md):
- `/camera/depth/points` (sensor-data QoS, depth 1) keeps only the newest cloud;
  `/joint_states` fills a short history (JointHistory). Both callbacks only store.
- A loop thread at `rate_hz` (wall clock: the compute budget is wall time, whatever the
  sim's real-time factor), outside the SingleThreadedExecutor that serves the callbacks,
  takes the newest cloud and runs one cycle, so joint states keep arriving during
  inference; a cloud that is replaced before a cycle takes it is dropped, never queued.
- One cycle (`GraspPipeline.process`): joint state at the cloud's own stamp (within
  `joint_state_tolerance_s`) -> FK camera pose -> PointCloud2 to (N,3) float32 with NaN/Inf
  dropped -> world frame -> crop box -> camera frame -> GraspDetector (with the support plane
  z = `support_z` in the camera frame, for its objectness prior) -> top-K -> world.
- `/best_grasp` (reliable, transient-local, depth 1): top-1 in the top-level fields and all
  top-K in `candidates`, both from the same array; header frame `world`, stamp = the cloud's.
  No grasp: nothing is published and the log says why (throttled per reason).
- `/grasp_poses`: DELETEALL then the top-K grippers (graspnet_ros.markers).

Startup refuses invalid parameters (exit 2, naming each) and a missing or incompatible
checkpoint (exit 1, with the load report and what to do); random weights only with the
explicit `allow_random_weights:=true` (tests).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspnet_ros.detector_params import DEFAULT_CHECKPOINT, DetectorParams, ParameterError
from ros_common.joint_states import JointHistory
from ros_common.stamps import ns_from_stamp
from ros_common.cloud import CloudLayoutError, cloud_to_xyz_with_count
from graspnet_ros.pointcloud import crop_box_mask
from ros_common.transforms import invert_transform, transform_points
from graspnet_ros.support_plane import support_plane_in_camera
from panda_description import CAMERA_FRAME, WORLD_FRAME

REPO_ROOT = Path(__file__).resolve().parents[1]
CLOUD_TOPIC = "/camera/depth/points"
JOINT_TOPIC = "/joint_states"
BEST_GRASP_TOPIC = "/best_grasp"
MARKER_TOPIC = "/grasp_poses"
WORLD_ALIASES = (WORLD_FRAME, "panda_link0")
WARN_PERIOD_S = 5.0      # throttle of each kind of warning
DIAG_PERIOD_S = 5.0      # throttle of the per-cycle diagnostic line
JOINT_WAIT_S = 0.25      # how long a cycle waits for the joint state of its cloud's stamp

EXIT_BAD_PARAMS = 2
EXIT_NO_WEIGHTS = 1


# ---------------------------------------------------------------------------------------
# Plain parts (no ROS graph): frames, one cycle, the BestGrasp message
# ---------------------------------------------------------------------------------------

class UnknownFrame(LookupError):
    pass


def cloud_frame_pose(frame_id: str, q: np.ndarray, kinematics) -> np.ndarray:
    """4x4 pose in world of the frame a cloud is expressed in, at joint positions q.

    camera_optical_frame, world/panda_link0 and any frame of the Panda model are known;
    anything else raises UnknownFrame.
    """
    frame = frame_id.lstrip("/")
    if frame == CAMERA_FRAME:
        return kinematics.camera_pose(q)
    if frame in WORLD_ALIASES:
        return np.eye(4)
    try:
        return kinematics.fk(q, frame)
    except KeyError:
        raise UnknownFrame(f"unknown frame '{frame_id}' (expected {CAMERA_FRAME}, "
                           f"{WORLD_FRAME} or a frame of the Panda model)") from None


def grasps_to_world(rows: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """(K,17) grasp rows in the camera frame -> world (R' = R_wc R, t' = R_wc t + t_wc)."""
    rows = np.array(rows, dtype=np.float64).reshape(-1, 17)
    Rwc, twc = T_world_cam[:3, :3], T_world_cam[:3, 3]
    R = rows[:, 4:13].reshape(-1, 3, 3)
    rows[:, 4:13] = np.einsum("ij,njk->nik", Rwc, R).reshape(-1, 9)
    rows[:, 13:16] = rows[:, 13:16] @ Rwc.T + twc
    return rows


def rows_of(grasps) -> np.ndarray:
    """The (M,17) array of whatever grasp container the detector returns."""
    if hasattr(grasps, "to_array"):
        return np.asarray(grasps.to_array(), dtype=np.float64).reshape(-1, 17)
    return np.asarray(grasps, dtype=np.float64).reshape(-1, 17)


@dataclass
class CycleResult:
    """What one cycle did. grasps: (K,17) in world, score-descending (empty: see reason)."""

    grasps: np.ndarray
    reason: str = ""               # why there are no grasps ("" when there are)
    reason_key: str = ""           # a short key for per-reason log throttling
    counts: dict[str, int] = field(default_factory=dict)
    timings_ms: dict[str, float] = field(default_factory=dict)
    detector_counts: dict[str, int] = field(default_factory=dict)
    detector_timings_ms: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return len(self.grasps) > 0

    def diagnostic(self) -> str:
        c, dc, dt = self.counts, self.detector_counts, self.detector_timings_ms
        top = f"{self.grasps[0, 0]:.3f}" if self.ok else "-"
        return (f"points in {c.get('in', 0)} (finite {c.get('finite', 0)}) -> crop "
                f"{c.get('cropped', 0)}; inference {self.timings_ms.get('detect', 0.0):.0f} ms "
                f"(network {dt.get('network', 0.0):.0f}, collision {dt.get('collision', 0.0):.0f}, "
                f"nms {dt.get('nms', 0.0):.0f}); candidates {dc.get('decoded', 0)} -> "
                f"collision-free {dc.get('collision_free', 0)} (of {dc.get('collision_checked', 0)} "
                f"checked, best first) -> NMS {dc.get('after_nms', 0)} "
                f"-> top-K {len(self.grasps)}; top score {top}; read "
                f"{self.timings_ms.get('read', 0.0):.0f} ms, cycle "
                f"{self.timings_ms.get('total', 0.0):.0f} ms")


# what the collision filter tested, for the reason given when every grasp collides
COLLIDER_WORDS = {"panda": "the open Panda hand: fingers, housing or approach corridor",
                  "graspnet": "graspnet-baseline's thin fingers at the predicted width"}


def no_grasp_reason(n_points: int, counts: dict[str, int], max_object_prob: float | None,
                    collision_model: str = "panda", min_object_height: float = 0.0,
                    support_z: float | None = None) -> str:
    """Why a detection gave nothing, in the stage where the grasps ran out."""
    text = (f"the detector found no grasp in {n_points} cropped points (decoded "
            f"{counts.get('decoded', 0)}, collision-free {counts.get('collision_free', 0)}, "
            f"after NMS {counts.get('after_nms', 0)})")
    if counts.get("decoded", 0) == 0 and max_object_prob is not None:
        text += (": the network took none of its seed points for an object (highest "
                 f"object probability {max_object_prob:.0%})")
        if min_object_height > 0 and support_z is not None:
            text += (f", and no seed stands more than {min_object_height} m above the support "
                     f"plane z = {support_z} m (world)")
        return text
    if counts.get("decoded", 0) > 0 and counts.get("collision_free", 0) == 0:
        return (text + f": every decoded grasp collides with the cloud "
                f"({COLLIDER_WORDS.get(collision_model, collision_model)}; collision_model "
                f"'{collision_model}')")
    return text


class GraspPipeline:
    """One detection cycle on a cloud already read from its message (no ROS here)."""

    def __init__(self, params: DetectorParams, detector):
        self.params = params
        self.detector = detector

    def process(self, points: np.ndarray, n_in: int, T_world_cloud: np.ndarray,
                T_world_cam: np.ndarray) -> CycleResult:
        """points: finite (N,3) in the cloud's frame; n_in: points in the message."""
        p = self.params
        t0 = time.perf_counter()
        res = CycleResult(np.empty((0, 17)), counts={"in": int(n_in), "finite": len(points)})
        if len(points) == 0:
            res.reason_key = "empty" if n_in == 0 else "no_finite"
            res.reason = ("the cloud is empty" if n_in == 0 else
                          f"the cloud has no finite points (all {n_in} are NaN/Inf)")
            return self._done(res, t0)
        mask = crop_box_mask(points, p.crop_lower, p.crop_upper, T=T_world_cloud)
        res.counts["cropped"] = int(mask.sum())
        if not mask.any():
            res.reason_key = "crop"
            res.reason = (f"no point of {len(points)} lies in the crop box "
                          f"x[{p.crop_x_min}, {p.crop_x_max}] y[{p.crop_y_min}, {p.crop_y_max}] "
                          f"z[{p.crop_z_min}, {p.crop_z_max}] (world)")
            return self._done(res, t0)
        T_cam_cloud = invert_transform(T_world_cam) @ T_world_cloud
        if np.allclose(T_cam_cloud, np.eye(4), rtol=0.0, atol=1e-12):
            T_cam_cloud = np.eye(4)     # a camera-frame cloud stays bit for bit as it came
        cam = transform_points(points[mask] if not mask.all() else points, T_cam_cloud)
        t1 = time.perf_counter()
        plane = support_plane_in_camera(T_world_cam, p.support_z)
        out = self.detector.detect(cam, support_plane=plane)
        res.timings_ms["detect"] = (time.perf_counter() - t1) * 1e3
        res.detector_counts = dict(getattr(out, "counts", {}) or {})
        res.detector_timings_ms = dict(getattr(out, "timings_ms", {}) or {})
        rows = rows_of(out.grasps)
        rows = rows[np.argsort(-rows[:, 0], kind="stable")][: p.top_k]
        rows = rows[np.isfinite(rows).all(axis=1)]
        if len(rows) == 0:
            res.reason_key = "no_grasp"
            res.reason = no_grasp_reason(len(cam), res.detector_counts,
                                         getattr(out, "max_object_prob", None), p.collision_model,
                                         p.min_object_height, p.support_z)
            return self._done(res, t0)
        res.grasps = grasps_to_world(rows, T_world_cam)
        return self._done(res, t0)

    @staticmethod
    def _done(res: CycleResult, t0: float) -> CycleResult:
        res.timings_ms["total"] = (time.perf_counter() - t0) * 1e3
        return res


def quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation
    return Rotation.from_matrix(np.asarray(R, dtype=np.float64).reshape(3, 3)).as_quat()


def best_grasp_msg(rows: np.ndarray, stamp, frame_id: str = WORLD_FRAME):
    """grasp_interfaces/BestGrasp from (K>=1,17) rows, score-descending: top-level = row 0,
    candidates = all rows (candidates[0] equals the top-level fields exactly)."""
    from grasp_interfaces.msg import BestGrasp, GraspCandidate
    from geometry_msgs.msg import Point, Pose, Quaternion

    msg = BestGrasp()
    msg.pose.header.frame_id = frame_id
    msg.pose.header.stamp = stamp
    for row in np.asarray(rows, dtype=np.float64).reshape(-1, 17):
        qx, qy, qz, qw = (float(v) for v in quaternion_xyzw(row[4:13]))
        pose = Pose(position=Point(x=float(row[13]), y=float(row[14]), z=float(row[15])),
                    orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))
        msg.candidates.append(GraspCandidate(pose=pose, width=float(row[1]),
                                             depth=float(row[3]), score=float(row[0])))
    top = msg.candidates[0]
    msg.pose.pose = Pose(position=Point(x=top.pose.position.x, y=top.pose.position.y,
                                        z=top.pose.position.z),
                         orientation=Quaternion(x=top.pose.orientation.x,
                                                y=top.pose.orientation.y,
                                                z=top.pose.orientation.z,
                                                w=top.pose.orientation.w))
    msg.width, msg.depth, msg.score = top.width, top.depth, top.score
    return msg


def resolve_checkpoint(path: str) -> tuple[Path | None, list[Path]]:
    """The existing file `path` names (relative: cwd, then the repository root), and the
    places tried."""
    p = Path(os.path.expanduser(path))
    tried = [p] if p.is_absolute() else list(dict.fromkeys([Path.cwd() / p, REPO_ROOT / p]))
    for cand in tried:
        if cand.is_file():
            return cand.resolve(), tried
    return None, tried


class WeightsError(RuntimeError):
    """The detector cannot start: no usable weights (message says what to do)."""


def build_detector(params: DetectorParams, log_info, log_warn):
    """GraspDetector from the parameters; raises WeightsError with the load report."""
    from graspnet_ros.grasp_detector import DetectorConfig, GraspDetector

    found, tried = resolve_checkpoint(params.checkpoint_path)
    where = ", ".join(str(t) for t in tried)
    if found is None and not params.allow_random_weights:
        raise WeightsError(
            f"GraspNet checkpoint not found: checkpoint_path '{params.checkpoint_path}' "
            f"(tried {where}). Refusing to run on random weights. To fix: put the weights at "
            f"{REPO_ROOT / DEFAULT_CHECKPOINT} (the weights this repository ships), or pass "
            f"`--ros-args -p checkpoint_path:=/abs/path/checkpoint-rs.tar` (graspnet-baseline's "
            f"official RealSense weights, a .tar holding model_state_dict), or, for tests "
            f"only, `-p allow_random_weights:=true`.")
    cfg = DetectorConfig(
        num_point=params.num_point, voxel_size=params.voxel_size, top_k=params.top_k,
        run_collision=params.run_collision, collision_model=params.collision_model,
        hand_voxel_size=params.hand_voxel_size, hand_max_points=params.hand_max_points,
        collision_voxel_size=params.collision_voxel_size,
        collision_thresh=params.collision_thresh, approach_dist=params.approach_dist,
        min_object_height=params.min_object_height, device=params.device, seed=params.seed,
        num_threads=params.torch_threads or None,
        checkpoint_path=str(found) if found is not None else None,
        allow_random_weights=found is None and params.allow_random_weights)
    try:
        detector = GraspDetector(cfg)
    except Exception as e:  # a mismatched or unreadable file: the report is in the message
        raise WeightsError(
            f"GraspNet checkpoint {found} could not be loaded: {type(e).__name__}: {e}\n"
            f"To fix: pass `-p checkpoint_path:=` a graspnet-baseline checkpoint (162 "
            f"tensors, 1,025,964 parameters, as checkpoint-rs.tar).") from e
    report = getattr(detector, "load_report", None)
    if found is None:
        log_warn(f"RANDOM WEIGHTS: no checkpoint at '{params.checkpoint_path}' (tried {where}); "
                 f"allow_random_weights is true, so GraspNet runs with random initial weights. "
                 f"Its grasps are meaningless: use this for tests only.")
    else:
        log_info(f"weights loaded: {report if report is not None else found}")
    log_info(f"detector on {getattr(detector, 'device', params.device)}: num_point "
             f"{params.num_point}, voxel {params.voxel_size} m, top_k {params.top_k}, "
             f"collision filter {params.collision_model if params.run_collision else 'off'}")
    return detector


# ---------------------------------------------------------------------------------------
# The node: callbacks store, a loop thread runs one cycle per period
# ---------------------------------------------------------------------------------------

def make_node_class():
    from rclpy.node import Node
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
    from sensor_msgs.msg import JointState, PointCloud2
    from visualization_msgs.msg import MarkerArray

    from graspnet_ros.markers import grasp_markers
    from grasp_interfaces.msg import BestGrasp
    from panda_description import PandaKinematics

    class DetectorNode(Node):
        def __init__(self, name: str = "graspnet_detector"):
            super().__init__(name)
            self._warned: dict[str, float] = {}

        def setup(self, params: DetectorParams, detector) -> None:
            self.params = params
            self.pipeline = GraspPipeline(params, detector)
            self.kinematics = PandaKinematics()   # used by the timer thread only
            self.history = JointHistory(horizon_s=5.0)
            self._lock = threading.Lock()
            self._latest = None
            self._dropped = 0
            self._cycles = 0
            self._published = 0
            self._last_diag = 0.0
            self._cycles_since_diag = 0

            sensor_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                    reliability=ReliabilityPolicy.BEST_EFFORT,
                                    durability=DurabilityPolicy.VOLATILE)
            joint_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                                   reliability=ReliabilityPolicy.BEST_EFFORT,
                                   durability=DurabilityPolicy.VOLATILE)
            latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.best_pub = self.create_publisher(BestGrasp, BEST_GRASP_TOPIC, latched)
            self.marker_pub = self.create_publisher(MarkerArray, MARKER_TOPIC, 1)
            self.create_subscription(JointState, JOINT_TOPIC, self._on_joints, joint_qos)
            self.create_subscription(PointCloud2, CLOUD_TOPIC, self._on_cloud, sensor_qos)
            self._stop = threading.Event()
            self._loop = threading.Thread(target=self._run_cycles, name="graspnet_cycles",
                                          daemon=True)
            self._loop.start()
            self.get_logger().info(
                f"ready: {CLOUD_TOPIC} + {JOINT_TOPIC} -> {BEST_GRASP_TOPIC}, {MARKER_TOPIC} "
                f"at {params.rate_hz} Hz; crop x[{params.crop_x_min}, {params.crop_x_max}] "
                f"y[{params.crop_y_min}, {params.crop_y_max}] z[{params.crop_z_min}, "
                f"{params.crop_z_max}] in {WORLD_FRAME}; object seeds: objectness"
                + (f" or {params.min_object_height} m above z = {params.support_z}"
                   if params.min_object_height > 0 else " alone"))

        # -- callbacks: store only ------------------------------------------------------
        def _on_joints(self, msg) -> None:
            self.history.add_msg(msg)

        def _on_cloud(self, msg) -> None:
            arrived_ns = self.get_clock().now().nanoseconds
            with self._lock:
                if self._latest is not None:
                    self._dropped += 1
                self._latest = (msg, arrived_ns)

        # -- logging ---------------------------------------------------------------------
        def warn_throttled(self, key: str, text: str, period_s: float = WARN_PERIOD_S) -> None:
            now = time.monotonic()
            if now - self._warned.get(key, -math.inf) >= period_s:
                self._warned[key] = now
                self.get_logger().warning(text)

        # -- the cycle loop: one cycle on the newest cloud at rate_hz --------------------
        def _run_cycles(self) -> None:
            """Starts a cycle every 1/rate_hz s of wall time (at once when one overran, never
            in a burst to catch up). On its own thread, beside a SingleThreadedExecutor for
            the store-only callbacks: rclpy's MultiThreadedExecutor spins hot while an
            entity is ready but its callback group busy (a long timer callback, or a callback
            not yet taken by a worker), and that spin takes the GIL from the network:
            inference went from 1 s to 5-24 s in bench_detector_latency."""
            period = 1.0 / self.params.rate_hz
            next_start = time.monotonic()
            while not self._stop.wait(max(0.0, next_start - time.monotonic())):
                next_start = max(next_start + period, time.monotonic())
                self._cycle()

        def stop_cycles(self, timeout_s: float = 5.0) -> None:
            """Ends the cycle loop after the cycle in progress (if any)."""
            if hasattr(self, "_stop"):
                self._stop.set()
                self._loop.join(timeout_s)

        def _cycle(self) -> None:
            with self._lock:
                latest, self._latest = self._latest, None
            if latest is None:
                return
            msg, arrived_ns = latest
            try:
                self._process(msg, arrived_ns)
            except Exception as e:  # one bad frame must not end the node
                if not self.context.ok():
                    return      # shutting down mid-cycle: the publishers are gone
                self.get_logger().error(f"cycle failed on the cloud stamped "
                                        f"{ns_from_stamp(msg.header.stamp) * 1e-9:.3f}: "
                                        f"{type(e).__name__}: {e}")

        def _process(self, msg, arrived_ns: int) -> None:
            self._cycles += 1
            taken_ns = self.get_clock().now().nanoseconds
            stamp_ns = ns_from_stamp(msg.header.stamp)
            stamp_s = stamp_ns * 1e-9
            frame = msg.header.frame_id
            if (frame.lstrip("/") not in (CAMERA_FRAME, *WORLD_ALIASES)
                    and not self.kinematics.model.existFrame(frame.lstrip("/"))):
                self.warn_throttled("frame", f"skipping the cloud stamped {stamp_s:.3f}: "
                                    f"unknown frame '{frame}' (expected {CAMERA_FRAME})")
                return
            tol = self.params.joint_state_tolerance_s
            look = self.history.wait_lookup(stamp_ns, tol, timeout_s=JOINT_WAIT_S)
            if not look.ok:
                newest = "none received" if look.newest_ns is None else \
                    f"newest {look.newest_ns * 1e-9:.3f}"
                self.warn_throttled("joints", f"skipping the cloud stamped {stamp_s:.3f}: no "
                                    f"joint state within {tol} s of its stamp (gap "
                                    f"{look.gap_s:.3f} s; {newest})")
                return
            t_read = time.perf_counter()
            try:
                points, n_in = cloud_to_xyz_with_count(msg)
            except CloudLayoutError as e:
                self.warn_throttled("layout", f"skipping the cloud stamped {stamp_s:.3f}: "
                                    f"unreadable PointCloud2 layout: {e}")
                return
            T_world_cam = self.kinematics.camera_pose(look.q)
            T_world_cloud = cloud_frame_pose(frame, look.q, self.kinematics)
            read_ms = (time.perf_counter() - t_read) * 1e3
            res = self.pipeline.process(points, n_in, T_world_cloud, T_world_cam)
            res.timings_ms["read"] = read_ms
            if res.ok:
                self.best_pub.publish(best_grasp_msg(res.grasps, msg.header.stamp))
                self.marker_pub.publish(grasp_markers(res.grasps, WORLD_FRAME,
                                                      msg.header.stamp))
                self._published += 1
            else:
                self.warn_throttled(res.reason_key, f"no grasp for the cloud stamped "
                                    f"{stamp_s:.3f}: {res.reason}; nothing published")
            self._diagnostic(res, stamp_ns, arrived_ns, taken_ns)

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
                f"published {self._published}, superseded clouds {dropped} "
                f"({self._cycles_since_diag} cycles since the last line)")
            self._last_diag = now
            self._cycles_since_diag = 0

    return DetectorNode


def main(argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from graspnet_ros.detector_params import declare_and_read

    rclpy.init(args=argv if argv is not None else sys.argv)
    node = make_node_class()()
    log = node.get_logger()
    try:
        try:
            params = declare_and_read(node)
        except ParameterError as e:
            for name, why in e.problems.items():
                log.fatal(f"invalid parameter {name}: {why}")
            return EXIT_BAD_PARAMS
        try:
            detector = build_detector(params, log.info, log.warning)
        except WeightsError as e:
            log.fatal(str(e))
            return EXIT_NO_WEIGHTS
        node.setup(params, detector)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            node.stop_cycles()
            executor.shutdown(timeout_sec=1.0)
    finally:
        node.stop_cycles()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
