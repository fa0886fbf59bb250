"""/tf and /tf_static into a TfBuffer, as tf2_ros.TransformListener does (there is no tf2_ros wheel).

`TfListener(node)` subscribes to `/tf` (reliable, volatile, depth 100: a burst of links
from several broadcasters must not push one out) and `/tf_static` (reliable,
transient-local, depth 1, as tf2's static broadcaster publishes it, so a late joiner still
gets every static link). Its callbacks only store into the buffer and wake the threads that
wait in `wait_lookup`; lookups may come from any thread (the buffer takes its own lock).

Frame names are taken without a leading '/', as tf2 does. A transform the buffer refuses
(not rigid, not finite, closing a loop, one frame empty) is skipped with a throttled warning
naming it; the other transforms of the message are kept.
"""

from __future__ import annotations

import threading
import time

import numpy as np
from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from tf2_msgs.msg import TFMessage

from ros_common import names, qos
from ros_common.stamps import ns_from_stamp
from ros_common.tf_buffer import ExtrapolationError, TfBuffer, TransformError

TF_DEPTH = 100
WARN_PERIOD_S = 5.0


def tf_qos() -> QoSProfile:
    """What tf2_ros's listener asks of /tf: reliable, volatile, depth 100."""
    return QoSProfile(depth=TF_DEPTH, reliability=ReliabilityPolicy.RELIABLE)


def transform_msg(parent: str, child: str, translation, quaternion_xyzw, stamp) -> TransformStamped:
    """geometry_msgs/TransformStamped: the pose of `child` in `parent` [m; x, y, z, w] at stamp."""
    msg = TransformStamped()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp, parent, child
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = (float(v) for v in translation)
    r.x, r.y, r.z, r.w = (float(v) for v in quaternion_xyzw)
    return msg


def frame_name(frame_id: str) -> str:
    """A header frame_id as the buffer keys it (no leading '/')."""
    return frame_id.lstrip("/")


def store_tf_message(buffer: TfBuffer, msg: TFMessage, static: bool) -> dict[tuple[str, str], Exception]:
    """Puts a TFMessage's transforms into buffer; returns the refused ones, (parent, child) -> why."""
    refused = {}
    for ts in msg.transforms:
        parent, child = frame_name(ts.header.frame_id), frame_name(ts.child_frame_id)
        t, r = ts.transform.translation, ts.transform.rotation
        try:
            buffer.set_transform_tq(parent, child, (t.x, t.y, t.z), (r.x, r.y, r.z, r.w),
                                    ns_from_stamp(ts.header.stamp), static=static)
        except (ValueError, TypeError) as e:
            refused[(parent, child)] = e
    return refused


class TfListener:
    """Feeds a TfBuffer from /tf (dynamic links) and /tf_static (static links)."""

    def __init__(self, node: Node, buffer: TfBuffer | None = None, cache_s: float = 10.0,
                 callback_group=None) -> None:
        self.node = node
        self.buffer = buffer if buffer is not None else TfBuffer(cache_s=cache_s)
        self.received = {"tf": 0, "tf_static": 0}      # messages, for diagnostics
        self._cond = threading.Condition()
        self._warned: dict[str, float] = {}
        self._subs = [
            node.create_subscription(TFMessage, names.TF, self._on_tf, tf_qos(),
                                     callback_group=callback_group),
            node.create_subscription(TFMessage, names.TF_STATIC, self._on_tf_static, qos.latched(),
                                     callback_group=callback_group),
        ]

    # -- callbacks: store only ------------------------------------------------------------
    def _on_tf(self, msg: TFMessage) -> None:
        self._store(msg, static=False)

    def _on_tf_static(self, msg: TFMessage) -> None:
        self._store(msg, static=True)

    def _store(self, msg: TFMessage, static: bool) -> None:
        for (parent, child), e in store_tf_message(self.buffer, msg, static).items():
            self._warn(f"{parent}->{child}", f"ignored the transform {parent!r} -> {child!r} on "
                       f"{names.TF_STATIC if static else names.TF}: {e}")
        with self._cond:
            self.received["tf_static" if static else "tf"] += 1
            self._cond.notify_all()

    def _warn(self, key: str, text: str) -> None:
        now = time.monotonic()
        if now - self._warned.get(key, -WARN_PERIOD_S) >= WARN_PERIOD_S:
            self._warned[key] = now
            self.node.get_logger().warning(text)

    # -- reading ---------------------------------------------------------------------------
    def lookup(self, target_frame: str, source_frame: str, stamp_ns: int,
               tolerance_s: float = 0.0) -> np.ndarray:
        """T_target_source at stamp_ns (0: the latest common time); raises TransformError."""
        return self.buffer.lookup(frame_name(target_frame), frame_name(source_frame), stamp_ns,
                                  tolerance_s)

    def wait_lookup(self, target_frame: str, source_frame: str, stamp_ns: int, timeout_s: float,
                    tolerance_s: float = 0.0) -> np.ndarray:
        """lookup(), but while the buffer cannot answer yet (the links have not reached the
        stamp, or a frame has not been heard of), waits up to timeout_s for more /tf.

        A lookup into the past (the stamp is older than the history kept) fails at once:
        more messages cannot help it. After the timeout the last error is raised.
        """
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            with self._cond:
                seen = dict(self.received)
            try:
                return self.lookup(target_frame, source_frame, stamp_ns, tolerance_s)
            except ExtrapolationError as e:
                if not e.future:
                    raise
                error = e
            except TransformError as e:
                error = e
            left = deadline - time.monotonic()
            if left <= 0.0:
                raise error
            with self._cond:
                self._cond.wait_for(lambda: self.received != seen, timeout=left)

    def destroy(self) -> None:
        for sub in self._subs:
            self.node.destroy_subscription(sub)
        self._subs = []
