"""The browser 3D view of the running stack: robot, cloud, grasps, hand path, executor status.

    grasp-viewer [--ros-args -p port:=8080]        # live, from the stack's public topics
    grasp-viewer --recording out/demo-X/recording  # play a recording instead (no ROS graph)

A viser server serves the page from its wheel (no network access); open the URL the node
logs. It reads only public topics (never /sim/*): robot_description, joint_states, /tf,
/tf_static, the camera cloud (a grid subset of at most max_cloud_points, at most
cloud_rate_hz, placed in world_frame by TF at its stamp), best_grasp, grasp_run/planned_path
and grasp_run/events.
"""

from __future__ import annotations

import os
import struct
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import viser
from grasp_interfaces.msg import BestGrasp, RunEvent
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from grasp_view.scene import StackScene
from grasp_view.stack_view import StackView
from ros_common import names, qos
from ros_common.node_main import StartupError, run_node
from ros_common.params import declare_params, param
from ros_common.tf_listener import tf_qos

NODE_NAME = "grasp_viewer"
TF_WAIT_S = 1.0     # how long a cloud waits for TF at its stamp before it is drawn with the reason


@dataclass(frozen=True)
class ViewerParams:
    host: str = param("127.0.0.1", "address the page is served on (0.0.0.0: other machines too)")
    port: int = param(8080, "port of the page; a busy one is replaced by the next free one (logged)",
                      low=0, high=65535)
    max_cloud_points: int = param(30000, "cloud points drawn at most (every k-th row and column): "
                                  "what a browser on software GL still turns smoothly", low=1)
    cloud_rate_hz: float = param(5.0, "most cloud updates per second sent to the browser (the sim's "
                                 "camera gives 2)", unit="Hz",
                                 low=0.0, low_open=True)
    joint_rate_hz: float = param(10.0, "most robot pose updates per second sent to the browser",
                                 unit="Hz", low=0.0, low_open=True)
    world_frame: str = param("world", "frame the scene is drawn in")
    tf_tolerance_s: float = param(0.05, "how far TF may be from a cloud's stamp", unit="s", low=0.0)
    niceness: int = param(10, "added to the process's nice value at startup: the view yields the "
                          "CPU to the detector and the executor on a machine they share", low=0, high=19)


class ViewerNode(Node):
    def __init__(self, argv: Sequence[str] | None = None):
        super().__init__(NODE_NAME)
        self.params = p = declare_params(self, ViewerParams, argv)
        os.nice(p.niceness)
        try:
            self.server = viser.ViserServer(host=p.host, port=p.port, verbose=False)
        except OSError as e:
            raise StartupError(f"cannot serve the view on {p.host}:{p.port}: {e}") from None
        self.view = StackView(StackScene(self.server, "graspnet_ros: live"), p.world_frame,
                              p.max_cloud_points, p.tf_tolerance_s)
        self.create_subscription(TFMessage, names.TF, self._on_tf, tf_qos(), raw=True)
        self.create_subscription(TFMessage, names.TF_STATIC, lambda m: self.view.on_tf(m, static=True),
                                 qos.latched())
        self._lock = threading.Lock()
        self._cloud: PointCloud2 | None = None
        self._cloud_at = 0.0          # monotonic time it arrived
        self._drawn_at = 0.0          # monotonic time the last cloud was drawn
        self._joints_at = 0.0
        self.create_subscription(String, names.ROBOT_DESCRIPTION, self.view.on_robot_description, qos.latched())
        # Raw: 60 Hz joint states and TF are deserialised only when drawn (rclpy's cost per
        # message was most of the view's CPU use).
        self.create_subscription(JointState, names.JOINT_STATES, self._on_joints, qos.best_effort(1), raw=True)
        self.create_subscription(PointCloud2, names.CLOUD, self._on_cloud, qos.best_effort(1))
        self.create_subscription(BestGrasp, names.BEST_GRASP, self.view.on_best_grasp, qos.latched())
        self.create_subscription(MarkerArray, names.PLANNED_PATH, self.view.on_planned_path, qos.latched())
        self.create_subscription(RunEvent, names.EVENTS, self.view.on_event, qos.reliable(50))
        self.create_timer(min(0.2, 1.0 / p.cloud_rate_hz), self._draw_cloud)
        port = self.server.get_port()
        if p.port and port != p.port:
            self.get_logger().warn(f"port {p.port} is in use: serving on {port}")
        self.url = f"http://{'localhost' if p.host in ('127.0.0.1', '0.0.0.0') else p.host}:{port}/"
        self.get_logger().info(f"viewer: open {self.url}")

    def _on_joints(self, data: bytes) -> None:
        now = time.monotonic()
        if now - self._joints_at >= 1.0 / self.params.joint_rate_hz:
            self._joints_at = now
            self.view.on_joint_state(deserialize_message(data, JointState))

    def _on_tf(self, data: bytes) -> None:
        stamp_ns = first_stamp_ns(data)
        if stamp_ns is None:        # not little-endian CDR, or no transform: read it whole
            self.view.on_tf(deserialize_message(data, TFMessage))
        else:
            self.view.queue_tf(stamp_ns, lambda: deserialize_message(data, TFMessage))

    def _on_cloud(self, msg: PointCloud2) -> None:
        with self._lock:     # only the newest is drawn: a browser needs no backlog
            self._cloud, self._cloud_at = msg, time.monotonic()

    def _draw_cloud(self) -> None:
        with self._lock:
            msg = self._cloud
            if msg is None or time.monotonic() - self._drawn_at < 1.0 / self.params.cloud_rate_hz:
                return
            # TF for the cloud's stamp may still be on its way: wait for it up to TF_WAIT_S
            if not self.view.can_place(msg) and time.monotonic() - self._cloud_at < TF_WAIT_S:
                return
            self._cloud, self._drawn_at = None, time.monotonic()
        self.view.on_cloud(msg)

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


def first_stamp_ns(cdr: bytes) -> int | None:
    """The header stamp of a serialized TFMessage's first transform, read from its bytes.

    Little-endian CDR: a 4-byte encapsulation header (0x00 0x01), the sequence length
    (uint32), then the first TransformStamped, which starts with its stamp (int32 sec,
    uint32 nanosec). None for another encoding or an empty message."""
    if len(cdr) < 16 or cdr[:2] != b"\x00\x01":
        return None
    count, sec, nanosec = struct.unpack_from("<IiI", cdr, 4)
    return sec * 1_000_000_000 + nanosec if count else None


def main(argv: list[str] | None = None) -> int:
    args = list(argv if argv is not None else sys.argv)
    if "--recording" in args:
        from grasp_view.playback import main as play
        return play(args[1:])
    return run_node(ViewerNode, args, name=NODE_NAME)


if __name__ == "__main__":
    sys.exit(main())
