"""The snapshot taken at /grasp_run/start: BestGrasp, the cloud it came from, the joint states."""

import threading
from collections import deque
from dataclasses import dataclass

import numpy as np

from grasp_run.ros_convert import candidates_from_best
from ros_common.stamps import ns_from_stamp
from ros_common.cloud import cloud_to_xyz
from ros_common.transforms import transform_points
from grasp_run.screening import Snapshot
from panda_description import ARM_JOINTS, FINGER_JOINTS, PandaKinematics


@dataclass(frozen=True)
class JointSample:
    stamp_ns: int
    q: np.ndarray          # 7 arm joints [rad]
    fingers: np.ndarray    # 2 finger joints [m]


def joint_sample(msg) -> JointSample | None:
    """sensor_msgs/JointState -> arm and finger positions in panda_description's order."""
    index = {n: i for i, n in enumerate(msg.name)}
    if not all(n in index for n in ARM_JOINTS + FINGER_JOINTS):
        return None
    pos = np.asarray(msg.position, dtype=float)
    return JointSample(ns_from_stamp(msg.header.stamp), pos[[index[n] for n in ARM_JOINTS]],
                       pos[[index[n] for n in FINGER_JOINTS]])


class StampedBuffer:
    """Thread-safe ring of (stamp_ns, item), newest last."""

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

    def copy(self) -> list:
        with self._lock:
            return list(self._items)


class SnapshotError(RuntimeError):
    """Why no snapshot could be taken (shown in the service response)."""


def take_snapshot(best, clouds: StampedBuffer, joints: StampedBuffer, kin: PandaKinematics,
                  stamp_tol_s: float) -> Snapshot:
    """Copies what the start call may use: the BestGrasp, its cloud (matched by stamp; the
    latest one with a note if it is gone), the camera pose from the joint state at the
    cloud's stamp (FK, no tf2), and the latest joint state as the planning start."""
    if best is None:
        raise SnapshotError("no BestGrasp received on /best_grasp yet")
    latest_js = joints.latest()
    if latest_js is None:
        raise SnapshotError("no /joint_states received yet")
    notes = []
    want = ns_from_stamp(best.pose.header.stamp)
    tol_ns = int(stamp_tol_s * 1e9)
    found = clouds.nearest(want)
    if found is None:
        raise SnapshotError("no cloud received on /camera/depth/points yet")
    if abs(found[0] - want) > tol_ns:
        found = clouds.latest()
        notes.append(f"WARNING: the cloud of the BestGrasp (stamp {want * 1e-9:.3f} s) is no longer "
                     f"buffered; used the latest cloud (stamp {found[0] * 1e-9:.3f} s)")
    cloud_ns, cloud_msg = found
    js = joints.nearest(cloud_ns)
    if abs(js[0] - cloud_ns) > tol_ns:
        notes.append(f"WARNING: no joint state at the cloud's stamp; nearest is "
                     f"{(js[0] - cloud_ns) * 1e-6:+.1f} ms away")
    camera = kin.camera_pose(js[1].q)
    cloud_world = transform_points(cloud_to_xyz(cloud_msg), camera).astype(float)
    return Snapshot(cloud_world, latest_js[1].q.copy(), candidates_from_best(best), tuple(notes))
