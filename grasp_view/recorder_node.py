"""The recorder node: every topic of grasp_view.recording's table into a rosbag2 MCAP bag.

`ros2 run graspnet_ros recorder` / `grasp-recorder --ros-args -p output:=out/run/recording`
/ `python -m grasp_view.recorder_node`.

- Subscribes to each topic of RECORDED_TOPICS with `raw=True` (the CDR bytes, never
  deserialised: a cloud is 3.7 MB), with its publisher's QoS; latched topics
  transient-local, so /tf_static, robot_description, ... arrive however late it starts.
  grasp_run/events is also deserialised (small) to learn which clouds the picks froze.
  Never subscribes to /sim/* (ground truth is not part of a run).
- Log time is the wall-clock time the message was received (time.time_ns()), whatever
  use_sim_time says, as `ros2 bag record` does by default; header stamps keep sim time.
- Messages wait `delay_s` in a queue (grasp_view.recording.Recording) so a cloud's fate is
  known before it is written; SIGINT/SIGTERM flush the queue and close the bag (MCAP
  summary and metadata.yaml), which only then is readable.
"""

from __future__ import annotations

import resource
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from grasp_interfaces.msg import RunEvent
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from grasp_view.recording import (
    CLOUD_PERIOD_S,
    DELAY_S,
    RECORDED_TOPICS,
    BagWriter,
    RecordedTopic,
    Recording,
    bag_size_bytes,
    message_class,
)
from ros_common import names
from ros_common.node_main import StartupError, run_node
from ros_common.params import declare_params, param
from ros_common.stamps import ns_from_stamp

NODE_NAME = "recorder"


@dataclass(frozen=True)
class RecorderParams:
    output: str = param("", "the bag directory to create (rosbag2 layout: metadata.yaml and "
                        "<directory name>.mcap inside; it must not exist yet); \"\" = "
                        "recording_<UTC time> in the working directory")
    cloud_period_s: float = param(CLOUD_PERIOD_S, "besides every cloud a pick froze, one cloud "
                                  "kept per this much log time", unit="s", low=0.0, low_open=True)
    delay_s: float = param(DELAY_S, "log time each message waits before it is written, so that "
                           "a pick freezing a cloud (up to max_grasp_age_s after it) is seen first",
                           unit="s", low=0.0)
    compress: bool = param(True, "zstd-compressed MCAP chunks")


def subscription_qos(topic: RecordedTopic) -> QoSProfile:
    """The QoS the recorder asks for `topic`: its publisher's kind, at the table's depth."""
    return QoSProfile(
        depth=topic.depth,
        reliability=(ReliabilityPolicy.BEST_EFFORT if topic.qos == "sensor"
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if topic.qos == "latched"
                    else DurabilityPolicy.VOLATILE))


def default_output(now_s: float) -> str:
    return time.strftime("recording_%Y%m%d-%H%M%S", time.gmtime(now_s))


class RecorderNode(Node):
    """Callbacks hand each message's bytes and receive time to a Recording."""

    def __init__(self, argv: Sequence[str] | None = None):
        super().__init__(NODE_NAME)
        self.params = declare_params(self, RecorderParams, argv)
        self.output = Path(self.params.output or default_output(time.time()))
        if self.output.exists():
            raise StartupError(f"{self.output} exists already: a recording is never overwritten "
                               f"(pass another -p output:=DIR)")
        # Absolute names in the bag, as `ros2 bag record` writes them (a namespace shows).
        topics = [replace(t, name=self.resolve_topic_name(t.name)) for t in RECORDED_TOPICS]
        if any(t.name.startswith("/sim/") for t in topics):
            raise StartupError("refusing to record /sim/* (simulator ground truth)")
        self.output.parent.mkdir(parents=True, exist_ok=True)
        self.recording = Recording(BagWriter(self.output, topics, compress=self.params.compress),
                                   self.resolve_topic_name(names.CLOUD),
                                   self.params.cloud_period_s, self.params.delay_s)
        self._events_topic = self.resolve_topic_name(names.EVENTS)
        self._closed = False
        self._started_s = time.monotonic()
        for topic in topics:
            self.create_subscription(message_class(topic.msgtype), topic.name, self._on_message(topic.name),
                                     subscription_qos(topic), raw=True)
        self.get_logger().info(f"recording {len(topics)} topics into {self.output}/ "
                               f"(clouds: those picks froze and one per {self.params.cloud_period_s:g} s; "
                               f"written after {self.params.delay_s:g} s)")

    def _on_message(self, topic: str):
        events = topic == self._events_topic

        def received(data: bytes) -> None:
            log_time_ns = time.time_ns()
            if events:
                self.recording.snapshotted(cloud_stamp_of(data))
            self.recording.receive(topic, log_time_ns, data)
        return received

    def close(self) -> None:
        """Flushes the queue and closes the bag; logs what it holds."""
        if self._closed:
            return
        self._closed = True
        self.recording.close()
        rec, stats = self.recording, self.recording.writer.stats
        usage = resource.getrusage(resource.RUSAGE_SELF)
        counts = ", ".join(f"{t} {n}" for t, n in stats.counts.items())
        size = bag_size_bytes(self.output)
        self.get_logger().info(
            f"closed {self.output}: {size / 1e6:.1f} MB on disk, {sum(stats.bytes.values()) / 1e6:.1f} MB "
            f"serialized; messages: {counts}; clouds dropped by the rule {rec.dropped_clouds}; "
            f"delay queue peak {rec.peak_queued_bytes / 1e6:.1f} MB; process: peak RSS "
            f"{usage.ru_maxrss / 1e3:.0f} MB, CPU {usage.ru_utime + usage.ru_stime:.1f} s in "
            f"{time.monotonic() - self._started_s:.0f} s")

    def destroy_node(self) -> None:
        try:
            self.close()
        finally:
            super().destroy_node()


def cloud_stamp_of(event_cdr: bytes) -> int:
    """A serialized RunEvent's cloud_stamp [ns] (0 before its pick froze a cloud)."""
    return ns_from_stamp(deserialize_message(event_cdr, RunEvent).cloud_stamp)


def main(argv: list[str] | None = None) -> int:
    return run_node(RecorderNode, argv, name=NODE_NAME)


if __name__ == "__main__":
    sys.exit(main())
