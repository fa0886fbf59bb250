"""The snapshot a pick takes: the grasp candidates, the cloud they came from
(in world, placed by TF or by forward kinematics at its stamp) and the arm's state; nothing
later changes it."""

import threading
from collections import deque
from dataclasses import dataclass

import numpy as np

from grasp_run.grasp_pose import GraspCandidateIn
from panda_description import PandaKinematics
from ros_common.cloud import cloud_to_xyz
from ros_common.joint_states import JointHistory
from ros_common.tf_buffer import ExtrapolationError, TfBuffer, TransformError
from ros_common.transforms import transform_points


@dataclass(frozen=True)
class Snapshot:
    """Everything screening may use: fixed at the /grasp_run/start call, never updated."""

    cloud_world: np.ndarray             # (N, 3) [m], world frame
    q_start: np.ndarray                 # 7 arm joints [rad]: where planning starts
    candidates: list[GraspCandidateIn]  # score-descending, as the detector sent them
    notes: tuple[str, ...] = ()


class StampedBuffer:
    """Thread-safe ring of (stamp_ns, item), newest last (the recent clouds)."""

    def __init__(self, maxlen: int):
        self._items: deque = deque(maxlen=maxlen)
        self._lock = threading.Lock()

    def add(self, stamp_ns: int, item) -> None:
        with self._lock:
            self._items.append((stamp_ns, item))

    def latest(self):
        with self._lock:
            return self._items[-1] if self._items else None

    def nearest(self, stamp_ns: int) -> tuple[int, object] | None:
        """The item whose stamp is closest to stamp_ns (None when empty)."""
        with self._lock:
            if not self._items:
                return None
            return min(self._items, key=lambda it: abs(it[0] - stamp_ns))


class SnapshotError(RuntimeError):
    """Why no snapshot could be taken (shown in the service response)."""


@dataclass(frozen=True)
class TfFrames:
    """The TF source of cloud poses: the buffer the node's /tf listener fills and the frame
    the clouds are brought into."""

    buffer: TfBuffer
    world_frame: str


def _camera_pose_fk(stamp_ns: int, joints: JointHistory, kin: PandaKinematics,
                    stamp_tol_s: float, notes: list[str]) -> np.ndarray:
    look = joints.lookup(stamp_ns, stamp_tol_s)
    if not look.ok:
        look = joints.lookup(stamp_ns, joints.horizon_ns * 1e-9)
        if not look.ok:
            raise SnapshotError(f"no joint state near the cloud's stamp {stamp_ns * 1e-9:.3f} s")
        notes.append(f"WARNING: no joint state at the cloud's stamp; nearest is "
                     f"{look.gap_s * 1e3:.1f} ms away")
    return kin.camera_pose(look.q[:7])


def _cloud_pose_tf(cloud_msg, stamp_ns: int, tf: TfFrames, stamp_tol_s: float, nearest_s: float,
                   notes: list[str]) -> np.ndarray:
    frame = cloud_msg.header.frame_id.lstrip("/")
    where = (f"TF cannot place the cloud (frame {frame!r}, stamp {stamp_ns * 1e-9:.3f} s) in "
             f"{tf.world_frame!r}")
    try:
        return tf.buffer.lookup(tf.world_frame, frame, stamp_ns, stamp_tol_s)
    except ExtrapolationError as e:
        # As with joint states: the nearest TF sample, with a note, when none is at the stamp.
        try:
            T = tf.buffer.lookup(tf.world_frame, frame, stamp_ns, nearest_s)
        except TransformError:
            raise SnapshotError(f"{where}: {e}") from None
        notes.append(f"WARNING: no TF at the cloud's stamp ({e}); used the nearest sample")
        return T
    except TransformError as e:
        raise SnapshotError(f"{where}: {e}") from None


def cloud_in_world(cloud_msg, stamp_ns: int, joints: JointHistory, kin: PandaKinematics,
                   stamp_tol_s: float, tf: TfFrames | None = None) -> tuple[np.ndarray, list[str]]:
    """A PointCloud2 -> (N, 3) world points, with notes.

    With `tf`, the pose of the cloud's frame (its header's frame_id) in tf.world_frame at
    the cloud's stamp comes from the TF buffer. Without, the cloud is taken in the camera
    frame and the camera pose comes from forward kinematics of the joint state at its stamp.
    Either way a stamp with no sample within stamp_tol_s takes the nearest one within the
    joint-state horizon, with a note; beyond that, or when TF cannot connect the frames, a
    SnapshotError says why."""
    notes: list[str] = []
    if tf is not None:
        pose = _cloud_pose_tf(cloud_msg, stamp_ns, tf, stamp_tol_s, joints.horizon_ns * 1e-9, notes)
    else:
        pose = _camera_pose_fk(stamp_ns, joints, kin, stamp_tol_s, notes)
    return transform_points(cloud_to_xyz(cloud_msg), pose).astype(float), notes


def take_snapshot(candidates: list[GraspCandidateIn], grasp_stamp_ns: int, clouds: StampedBuffer,
                  joints: JointHistory, kin: PandaKinematics, stamp_tol_s: float,
                  tf: TfFrames | None = None, allow_cloud_fallback: bool = False) -> Snapshot:
    """Copies what the start call may use: the candidates, their cloud (matched by stamp) in
    world (cloud_in_world), and the latest joint state as the planning start. A BestGrasp
    whose cloud is no longer buffered is refused: screening it against another cloud would
    judge one view's grasps in another's geometry. allow_cloud_fallback takes the latest
    cloud instead, with a warning note."""
    latest_js = joints.latest()
    if latest_js is None:
        raise SnapshotError("no /joint_states received yet")
    notes = []
    found = clouds.nearest(grasp_stamp_ns)
    if found is None:
        raise SnapshotError("no cloud received on /camera/depth/points yet")
    if abs(found[0] - grasp_stamp_ns) > int(stamp_tol_s * 1e9):
        gone = (f"the cloud of the BestGrasp (stamp {grasp_stamp_ns * 1e-9:.3f} s) is no longer "
                f"buffered (nearest {found[0] * 1e-9:.3f} s)")
        if not allow_cloud_fallback:
            raise SnapshotError(f"{gone}: refused, its grasps belong to that view (a detector "
                                "slower than cloud_buffer_size clouds? allow_cloud_fallback:=true "
                                "screens them against the latest cloud)")
        found = clouds.latest()
        notes.append(f"WARNING: {gone}; allow_cloud_fallback: used the latest cloud (stamp "
                     f"{found[0] * 1e-9:.3f} s)")
    cloud_world, cloud_notes = cloud_in_world(found[1], found[0], joints, kin, stamp_tol_s, tf)
    return Snapshot(cloud_world, latest_js.q, candidates, tuple(notes + cloud_notes))
