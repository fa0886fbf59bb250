"""Recordings of a run as rosbag2 MCAP bags: the recorded topics, the cloud rule, writer, reader."""

from __future__ import annotations

import importlib
import struct
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from ros_common import names

if TYPE_CHECKING:
    from ros_common.tf_buffer import TfBuffer

QosKind = Literal["latched", "reliable", "sensor"]
BAG_VERSION = 9                  # rosbag2 metadata version of ROS 2 Jazzy
CLOUD_PERIOD_S = 10.0            # one cloud kept per this much log time, besides the snapshots
DELAY_S = 15.0                   # log time a message waits before it is written (CloudKeep)
REPO_ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class RecordedTopic:
    """One recorded topic: its name (relative, as in ros_common.names), type and QoS.

    `qos` is the publisher's kind: "latched" is reliable transient-local (the recorder
    subscribes so and the bag offers it, so `ros2 bag play` latches it again); "reliable"
    and "sensor" are volatile, reliable and best-effort. `depth` is the history depth of
    both the subscription and the offered profile."""

    name: str
    msgtype: str
    qos: QosKind
    depth: int


RECORDED_TOPICS: tuple[RecordedTopic, ...] = (
    RecordedTopic(names.TF, "tf2_msgs/msg/TFMessage", "reliable", 100),
    RecordedTopic(names.TF_STATIC, "tf2_msgs/msg/TFMessage", "latched", 1),
    RecordedTopic(names.ROBOT_DESCRIPTION, "std_msgs/msg/String", "latched", 1),
    RecordedTopic(names.JOINT_STATES, "sensor_msgs/msg/JointState", "reliable", 50),
    # Reliable, not sensor-data: a lost cloud could be the one a pick froze.
    RecordedTopic(names.CLOUD, "sensor_msgs/msg/PointCloud2", "reliable", 2),
    RecordedTopic(names.BEST_GRASP, "grasp_interfaces/msg/BestGrasp", "latched", 1),
    RecordedTopic(names.GRASP_MARKERS, "visualization_msgs/msg/MarkerArray", "reliable", 10),
    RecordedTopic(names.PLANNED_PATH, "visualization_msgs/msg/MarkerArray", "latched", 1),
    RecordedTopic(names.ARM_TRAJECTORY, "trajectory_msgs/msg/JointTrajectory", "reliable", 10),
    RecordedTopic(names.EVENTS, "grasp_interfaces/msg/RunEvent", "reliable", 50),
)

# rmw's "infinite" duration as rosbag2 (Jazzy) writes it in offered_qos_profiles.
_INFINITE = QosTime(9223372036, 854775807)


def offered_qos(topic: RecordedTopic) -> Qos:
    """The profile a bag offers for `topic`: what its publisher offers, so that `ros2 bag
    play` republishes /tf_static, /robot_description, ... transient-local."""
    latched = topic.qos == "latched"
    return Qos(QosHistory.KEEP_LAST, topic.depth,
               QosReliability.BEST_EFFORT if topic.qos == "sensor" else QosReliability.RELIABLE,
               QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
               _INFINITE, _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE, False)


def header_stamp_ns(cdr: bytes | memoryview) -> int:
    """The header stamp [ns] of a serialized message whose first field is a std_msgs/Header,
    read from its CDR bytes without deserialising the rest (a cloud is 3.7 MB)."""
    little = cdr[1] & 1   # encapsulation: 0x0001 CDR little-endian, 0x0000 big-endian
    sec, nanosec = struct.unpack_from("<iI" if little else ">iI", cdr, 4)
    return sec * 1_000_000_000 + nanosec


class CloudKeep:
    """Which clouds a recording keeps: every cloud a pick froze (a RunEvent's cloud_stamp
    names its header stamp), and otherwise one per `period_s` of log time.

    periodic() is asked once per cloud in arrival order; keep() later, once the snapshots
    that could name the cloud have been seen (the delay queue of Recording)."""

    def __init__(self, period_s: float = CLOUD_PERIOD_S):
        self._period_ns = int(period_s * 1e9)
        self._next_ns: int | None = None
        self._frozen: set[int] = set()

    def periodic(self, log_time_ns: int) -> bool:
        """True for the first cloud of each period (at least period_s after the last one)."""
        if self._next_ns is not None and log_time_ns < self._next_ns:
            return False
        self._next_ns = log_time_ns + self._period_ns
        return True

    def snapshotted(self, cloud_stamp_ns: int) -> None:
        """A pick froze the cloud stamped so (0: no cloud yet, ignored)."""
        if cloud_stamp_ns:
            self._frozen.add(cloud_stamp_ns)

    def keep(self, cloud_stamp_ns: int, periodic: bool) -> bool:
        return periodic or cloud_stamp_ns in self._frozen

    @property
    def frozen(self) -> frozenset[int]:
        return frozenset(self._frozen)


def message_class(msgtype: str) -> type:
    """The ROS message class of "pkg/msg/Type" (rosidl_runtime_py is not among the wheels)."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def _msg_files() -> Iterable[Path]:
    """This project's .msg files: the source tree's, else those the message build installed."""
    found = sorted(REPO_ROOT.glob("msg_defs/*/msg/*.msg"))
    if found:
        return found
    import sys
    return sorted(Path(sys.prefix, "share").glob("*/msg/*.msg"))


@cache
def typestore() -> Typestore:
    """ROS 2 Jazzy's types plus this project's (grasp_interfaces, and those the wheels lack)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for path in _msg_files():
        name = f"{path.parents[1].name}/msg/{path.stem}"
        if name not in store.fielddefs:
            types.update(get_types_from_msg(path.read_text(), name))
    store.register(types)
    return store


@dataclass
class WriteStats:
    """What a BagWriter wrote: messages and bytes (serialized, before compression) per topic."""

    counts: dict[str, int]
    bytes: dict[str, int]


class BagWriter:
    """A rosbag2 (version 9, MCAP storage, zstd-compressed chunks) bag of RECORDED_TOPICS.

    `path` is the bag's directory (as `ros2 bag record -o`): it holds metadata.yaml and
    <dir name>.mcap, and must not exist yet. Every topic's connection is created at open,
    with its offered QoS profile, so a topic that stayed silent still shows in the bag."""

    def __init__(self, path: str | Path, topics: Iterable[RecordedTopic] = RECORDED_TOPICS,
                 compress: bool = True):
        self.path = Path(path)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        if compress:
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        store = typestore()
        self._connections = {
            t.name: self._writer.add_connection(t.name, t.msgtype, typestore=store,
                                                offered_qos_profiles=[offered_qos(t)])
            for t in topics}
        self.stats = WriteStats({t: 0 for t in self._connections}, {t: 0 for t in self._connections})
        self._closed = False

    @property
    def mcap_path(self) -> Path:
        return self.path / f"{self.path.name}.mcap"

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """One serialized (CDR) message of `topic`, logged at log_time_ns [ns since the epoch]."""
        self._writer.write(self._connections[topic], log_time_ns, data)
        self.stats.counts[topic] += 1
        self.stats.bytes[topic] += len(data)

    def close(self) -> None:
        """Writes the MCAP summary and metadata.yaml; only then is the bag readable."""
        if not self._closed:
            self._closed = True
            self._writer.close()


@dataclass
class _Pending:
    topic: str
    log_time_ns: int
    data: bytes | memoryview
    cloud_stamp_ns: int = 0      # clouds only: header stamp
    periodic: bool = False       # clouds only: CloudKeep.periodic() at arrival


class Recording:
    """Receives every recorded message, holds it `delay_s` of log time, then writes it
    when CloudKeep keeps it (any message but a cloud is always kept).

    The delay lets a pick's RunEvent (it freezes a cloud up to the executor's
    max_grasp_age_s, 5 s, after the cloud's stamp) arrive before that cloud's fate is
    decided, while each topic is still written in log-time order. close() flushes the queue.
    Its memory is that of delay_s of every message, clouds dominating: 3.7 MB each at 2 Hz,
    about 110 MB at 15 s (peak_queued_bytes; measured 108 MB in the demo)."""

    def __init__(self, writer: BagWriter, cloud_topic: str = names.CLOUD,
                 cloud_period_s: float = CLOUD_PERIOD_S, delay_s: float = DELAY_S):
        self.writer, self.cloud_topic = writer, cloud_topic
        self.clouds = CloudKeep(cloud_period_s)
        self._delay_ns = int(delay_s * 1e9)
        self._queue: deque[_Pending] = deque()
        self.queued_bytes = self.peak_queued_bytes = 0
        self.dropped_clouds = 0

    def receive(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """One message as it arrives (log times non-decreasing); writes what has waited long enough."""
        item = _Pending(topic, log_time_ns, data)
        if topic == self.cloud_topic:
            item.cloud_stamp_ns = header_stamp_ns(data)
            item.periodic = self.clouds.periodic(log_time_ns)
        self._queue.append(item)
        self.queued_bytes += len(data)
        self.peak_queued_bytes = max(self.peak_queued_bytes, self.queued_bytes)
        self._write_until(log_time_ns - self._delay_ns)

    def snapshotted(self, cloud_stamp_ns: int) -> None:
        """A RunEvent's cloud_stamp: keep that cloud."""
        self.clouds.snapshotted(cloud_stamp_ns)

    def close(self) -> None:
        self._write_until(None)
        self.writer.close()

    def _write_until(self, log_time_ns: int | None) -> None:
        """Writes the queued messages logged at or before log_time_ns (None: all)."""
        while self._queue and (log_time_ns is None or self._queue[0].log_time_ns <= log_time_ns):
            item = self._queue.popleft()
            self.queued_bytes -= len(item.data)
            if item.topic == self.cloud_topic and not self.clouds.keep(item.cloud_stamp_ns, item.periodic):
                self.dropped_clouds += 1
                continue
            self.writer.write(item.topic, item.log_time_ns, item.data)


@dataclass(frozen=True)
class Recorded:
    """One recorded message: topic (absolute, as recorded), type, log time [ns], CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


def bag_directory(path: str | Path) -> Path:
    """The bag directory of `path`: the directory itself, or the one holding a .mcap file."""
    path = Path(path)
    return path.parent if path.suffix == ".mcap" else path


def read_recording(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[Recorded]:
    """The messages of a bag (its directory, or its .mcap file), in log-time order; `topics`
    (absolute names) picks some."""
    with Reader(bag_directory(path)) as reader:
        wanted = None if topics is None else set(topics)
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for conn, log_time_ns, data in reader.messages(connections=connections):
            yield Recorded(conn.topic, conn.msgtype, log_time_ns, bytes(data))


def deserialize(rec: Recorded) -> Any:
    """A recorded message as a rosbags message object (dataclass fields as in the .msg).

    Bytes after the last field are ignored, as ROS 2's deserializer does: rmw_fastrtps sizes
    a message by a bound, and one with float64 sequences (JointState; JointTrajectory, 8 bytes
    per point) comes out longer than its fields, which rosbags' deserialize_cdr refuses.
    ValueError: not CDR."""
    data = rec.data
    if len(data) < 4 or data[:2] not in (b"\x00\x00", b"\x00\x01"):
        raise ValueError(f"{rec.topic}: not CDR (encapsulation {data[:4].hex()})")
    store = typestore()
    msgdef = store.get_msgdef(rec.msgtype)
    read = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
    message, _end = read(data[4:], 0, msgdef.cls, store)
    return message


@dataclass(frozen=True)
class TopicSummary:
    topic: str
    msgtype: str
    count: int
    bytes: int           # serialized, before compression
    first_ns: int
    last_ns: int


def summarize(path: str | Path) -> list[TopicSummary]:
    """Per topic: type, message count and serialized bytes, first and last log time."""
    acc: dict[str, list] = {}
    for rec in read_recording(path):
        a = acc.setdefault(rec.topic, [rec.msgtype, 0, 0, rec.log_time_ns, rec.log_time_ns])
        a[1] += 1
        a[2] += len(rec.data)
        a[4] = rec.log_time_ns
    return [TopicSummary(t, *a) for t, a in sorted(acc.items())]


def bag_size_bytes(path: str | Path) -> int:
    """Bytes on disk of the bag directory's files."""
    return sum(p.stat().st_size for p in bag_directory(path).iterdir() if p.is_file())


def tf_buffer(records: Iterable[Recorded], cache_s: float = 1e6) -> TfBuffer:
    """A TfBuffer of the /tf and /tf_static messages among `records` (others are skipped),
    to place a recorded cloud at its stamp as the detector and executor did."""
    from ros_common.tf_buffer import TfBuffer  # scipy: kept out of the recorder's process

    buffer = TfBuffer(cache_s=cache_s, max_samples=10_000_000)
    for rec in records:
        if rec.topic not in (names.TF, names.TF_STATIC):
            continue
        for t in deserialize(rec).transforms:
            tr, q = t.transform.translation, t.transform.rotation
            stamp_ns = t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec
            buffer.set_transform_tq(t.header.frame_id.lstrip("/"), t.child_frame_id.lstrip("/"),
                                    (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w), stamp_ns,
                                    static=rec.topic == names.TF_STATIC)
    return buffer
