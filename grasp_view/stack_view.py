"""Routes the stack's messages to the scene: one method per topic, used live and in playback."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

import numpy as np
from grasp_interfaces.msg import RunEvent
from visualization_msgs.msg import Marker

from grasp_view.scene import StackScene
from ros_common.cloud import CloudLayoutError, cloud_to_xyz_decimated
from ros_common.stamps import ns_from_stamp
from ros_common.tf_buffer import TfBuffer, TransformError, matrix_from_tq
from ros_common.tf_listener import frame_name, store_tf_message

ANSWER_LINES = 14     # lines of an answer shown in the side panel (the report can be long)
JOINT_EPS_RAD = 1e-4      # joint motion below this is not redrawn
TF_QUEUE_LEN = 240        # dynamic TF messages kept for placing clouds: 4 s at 60 Hz


def pose_matrix(pose) -> np.ndarray:
    """geometry_msgs/Pose -> 4x4."""
    p, q = pose.position, pose.orientation
    return matrix_from_tq((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


class StackView:
    """Keeps what the scene needs between messages (TF, the last grasps) and draws each
    message as it comes. Message arguments are ROS message objects."""

    def __init__(self, scene: StackScene, world_frame: str = "world", max_cloud_points: int = 30000,
                 tf_tolerance_s: float = 0.05, tf_buffer: TfBuffer | None = None):
        self.scene, self.world_frame = scene, world_frame
        self.max_cloud_points, self.tf_tolerance_s = max_cloud_points, tf_tolerance_s
        self.tf = tf_buffer if tf_buffer is not None else TfBuffer(cache_s=10.0)
        self.cloud_times: deque[float] = deque(maxlen=10)    # wall times of drawn clouds
        self.tf_queue: deque[tuple[int, Callable]] = deque(maxlen=TF_QUEUE_LEN)  # (stamp ns, loader)
        self._joints: dict[str, float] = {}
        self.robot_loaded = False

    # -- robot --------------------------------------------------------------------------
    def on_robot_description(self, msg) -> None:
        self.scene.show_robot(msg.data)
        self.robot_loaded = True

    def on_joint_state(self, msg) -> None:
        """Moves the robot, unless no joint moved (most of the time: sending an unchanged
        pose costs the same forward kinematics and traffic)."""
        joints = dict(zip(msg.name, msg.position))
        if self._joints.keys() == joints.keys() and all(
                abs(joints[n] - self._joints[n]) < JOINT_EPS_RAD for n in joints):
            return
        self._joints = joints
        self.scene.show_joints(joints)

    def on_tf(self, msg, static: bool = False) -> None:
        """Static links go into the TF buffer at once; dynamic messages wait in a short queue
        until a cloud needs the ones around its stamp (storing every 60 Hz message in the
        buffer cost the view more CPU than drawing)."""
        if static:
            store_tf_message(self.tf, msg, static=True)
        elif msg.transforms:
            self.queue_tf(ns_from_stamp(msg.transforms[0].header.stamp), lambda: msg)

    def queue_tf(self, stamp_ns: int, load: Callable[[], object]) -> None:
        """A dynamic TFMessage stamped stamp_ns that load() returns when a cloud needs it (the
        live view passes serialized messages and deserialises only those)."""
        self.tf_queue.append((stamp_ns, load))

    def _take_tf_around(self, stamp_ns: int) -> None:
        """Moves the queued dynamic TF messages on either side of stamp_ns (the same one
        when a message has that stamp, as the sim's clouds do) into the buffer, so the lookup
        can interpolate there; older ones go, as no later cloud needs them."""
        before = [(t, load) for t, load in self.tf_queue if t <= stamp_ns]
        after = [(t, load) for t, load in self.tf_queue if t >= stamp_ns]
        for _, load in {t: (t, load) for t, load in before[-1:] + after[:1]}.values():
            store_tf_message(self.tf, load(), static=False)
        self.tf_queue = deque(after, maxlen=TF_QUEUE_LEN)

    # -- detector -----------------------------------------------------------------------
    def can_place(self, msg) -> bool:
        """Whether TF places the cloud yet: TF for a stamp may arrive after the cloud."""
        self._take_tf_around(ns_from_stamp(msg.header.stamp))
        return self.tf.can_transform(self.world_frame, frame_name(msg.header.frame_id),
                                     ns_from_stamp(msg.header.stamp), self.tf_tolerance_s)

    def on_cloud(self, msg) -> str:
        """Draws the cloud in the world frame at its stamp; returns what the panel says."""
        try:
            points, total = cloud_to_xyz_decimated(msg, self.max_cloud_points)
        except CloudLayoutError as e:
            return self._cloud_note(f"unreadable cloud: {e}")
        frame = frame_name(msg.header.frame_id)
        self._take_tf_around(ns_from_stamp(msg.header.stamp))
        try:
            T = self.tf.lookup(self.world_frame, frame, ns_from_stamp(msg.header.stamp), self.tf_tolerance_s)
        except TransformError as e:
            return self._cloud_note(f"cloud not placed: {e}")
        world = points @ T[:3, :3].T + T[:3, 3]
        self.cloud_times.append(time.monotonic())
        note = (f"cloud: {len(world)} of {total} points drawn, {self.cloud_rate_hz():.1f} Hz, "
                f"stamp {ns_from_stamp(msg.header.stamp) * 1e-9:.2f} s")
        self.scene.show_cloud(world, note)
        return note

    def _cloud_note(self, text: str) -> str:
        self.scene.stats.content = text
        return text

    def cloud_rate_hz(self) -> float:
        t = self.cloud_times
        return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0

    def on_best_grasp(self, msg) -> None:
        items = list(msg.candidates) or []
        poses = [pose_matrix(c.pose) for c in items]
        self.scene.show_grasps(np.array([T[:3, :3] for T in poses]).reshape(-1, 3, 3),
                               np.array([T[:3, 3] for T in poses]).reshape(-1, 3),
                               np.array([c.width for c in items]), np.array([c.depth for c in items]),
                               np.array([c.score for c in items]))

    # -- executor -----------------------------------------------------------------------
    def on_planned_path(self, msg) -> None:
        """The LINE_STRIP markers of a MarkerArray (the executor's hand path), in world."""
        paths = {}
        for m in msg.markers:
            if m.action == Marker.DELETEALL:
                paths.clear()
            elif m.type == Marker.LINE_STRIP and len(m.points) > 1:
                pts = np.array([[p.x, p.y, p.z] for p in m.points])
                rgb = tuple(int(255 * c) for c in (m.color.r, m.color.g, m.color.b))
                paths[m.ns or str(m.id)] = (pts, rgb)
        self.scene.show_paths(paths)

    def on_event(self, msg) -> None:
        """A RunEvent: the request and stage in the panel, an answer's text, the chosen grasp."""
        if msg.kind == RunEvent.REQUEST:
            self.scene.show_stage(f"{msg.request} requested {msg.detail}".strip())
        elif msg.kind == RunEvent.STAGE:
            self.scene.show_stage(f"{msg.request}: {msg.detail}")
        else:
            verdict = "succeeded" if msg.success else f"failed{' at ' + msg.stage if msg.stage else ''}"
            self.scene.show_stage(f"{msg.request} {verdict}")
            lines = msg.message.splitlines()
            more = [f"... ({len(lines) - ANSWER_LINES} more lines)"] if len(lines) > ANSWER_LINES else []
            self.scene.show_answer("\n".join([f"{msg.request}: {verdict}", *lines[:ANSWER_LINES], *more]))
        if msg.kind == RunEvent.REQUEST and msg.request in ("pick", "start"):
            self.scene.show_chosen(None, None)
        elif msg.has_grasp:
            T = pose_matrix(msg.grasp)
            self.scene.show_chosen(T[:3, :3], T[:3, 3], float(msg.width))
