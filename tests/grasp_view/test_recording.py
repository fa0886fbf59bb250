"""grasp_view.recording without ROS processes: the cloud rule, the delay queue, a bag round
trip of real serialized messages read back with rosbags, zstd chunks and offered QoS."""

import json
import math
import struct
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion, TransformStamped
from grasp_interfaces.msg import BestGrasp, GraspCandidate, RunEvent
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from grasp_view.recording import (
    RECORDED_TOPICS,
    BagWriter,
    CloudKeep,
    Recording,
    deserialize,
    header_stamp_ns,
    read_recording,
    summarize,
    typestore,
)
from ros_common import names
from ros_common.cloud import xyz_to_cloud
from ros_common.stamps import stamp_from_ns

S = 1_000_000_000
ABSOLUTE = [replace(t, name=t.name if t.name.startswith("/") else "/" + t.name) for t in RECORDED_TOPICS]
CLOUD = "/" + names.CLOUD
LATCHED = {"/tf_static", "/robot_description", "/best_grasp", "/grasp_run/planned_path"}


def small_cloud(stamp_ns: int, n: int = 50):
    pts = np.random.default_rng(stamp_ns % 1000).normal(size=(n, 3)).astype(np.float32)
    return xyz_to_cloud(pts, "camera_optical_frame", stamp_from_ns(stamp_ns))


# ------------------------------------------------------------------ the cloud rule
def test_one_cloud_per_period_by_log_time():
    keep = CloudKeep(period_s=10.0)
    kept = [t for t in np.arange(0, 35, 0.5) if keep.periodic(int(t * S))]
    assert kept == [0.0, 10.0, 20.0, 30.0]


def test_a_snapshotted_cloud_is_kept_and_a_zero_stamp_names_none():
    keep = CloudKeep()
    keep.snapshotted(0)
    keep.snapshotted(12 * S + 5)
    assert keep.keep(12 * S + 5, periodic=False)
    assert not keep.keep(12 * S, periodic=False) and not keep.keep(0, periodic=False)
    assert keep.keep(3 * S, periodic=True)
    assert keep.frozen == {12 * S + 5}


def feed(rec: Recording, until_s: float, snapshot_at: dict[float, float]) -> None:
    """Clouds at 2 Hz (stamp = log time + 100 s, as sim stamps differ from wall time), joint
    states at 10 Hz; snapshot_at: log time [s] -> the cloud log time [s] a RunEvent names."""
    for k in range(int(until_s * 10)):
        t = k / 10
        rec.receive("/joint_states", int(t * S), serialize_message(JointState(name=[f"{k}"])))
        if k % 5 == 0:
            rec.receive(CLOUD, int(t * S), serialize_message(small_cloud(int((t + 100) * S))))
        if round(t, 1) in snapshot_at:
            rec.snapshotted(int((snapshot_at[round(t, 1)] + 100) * S))


def test_the_delay_queue_keeps_snapshotted_clouds_in_order_and_flushes_at_close(tmp_path):
    rec = Recording(BagWriter(tmp_path / "bag", ABSOLUTE), CLOUD, cloud_period_s=10.0, delay_s=15.0)
    # a pick freezes the cloud of 12.5 s at 16 s (in time); one names 3.5 s only at 25 s (too late)
    feed(rec, 40.0, {16.0: 12.5, 25.0: 3.5})
    assert rec.queued_bytes > 0
    rec.close()
    clouds = [r for r in read_recording(tmp_path / "bag") if r.topic == CLOUD]
    assert [r.log_time_ns / S for r in clouds] == [0.0, 10.0, 12.5, 20.0, 30.0]
    assert [header_stamp_ns(r.data) for r in clouds] == [int((r.log_time_ns / S + 100) * S) for r in clouds]
    assert rec.dropped_clouds == 80 - 5
    js = [r.log_time_ns for r in read_recording(tmp_path / "bag") if r.topic == "/joint_states"]
    assert len(js) == 400 and js == sorted(js)
    assert rec.queued_bytes == 0 and rec.peak_queued_bytes >= 30 * len(serialize_message(small_cloud(0)))


def test_the_delay_queue_holds_delay_s_of_messages():
    class Sink:
        def __init__(self):
            self.written = []

        def write(self, topic, t, data):
            self.written.append(t)

    sink = Sink()
    rec = Recording(sink, CLOUD, delay_s=15.0)
    for k in range(300):
        rec.receive("/joint_states", k * S // 10, b"\0\1\0\0" + bytes(96))
        assert sink.written == [t * S // 10 for t in range(max(0, k - 150 + 1))]
    assert rec.queued_bytes == 150 * 100


def test_header_stamp_read_from_cdr_bytes():
    stamp = 1_797_000_123 * S + 456_789
    assert header_stamp_ns(serialize_message(small_cloud(stamp))) == stamp
    js = JointState()
    js.header.stamp = stamp_from_ns(stamp)
    data = serialize_message(js)
    big = b"\0\0\0\0" + struct.pack(">iI", stamp // S, stamp % S)
    assert header_stamp_ns(data) == stamp and header_stamp_ns(big) == stamp


# ------------------------------------------------------------------ the writer and reader
def pose(x: float) -> Pose:
    return Pose(position=Point(x=x, y=-0.2, z=0.3), orientation=Quaternion(x=0.0, y=0.6, z=0.0, w=0.8))


def real_messages() -> dict[str, object]:
    stamp = stamp_from_ns(42 * S + 7)
    best = BestGrasp(width=0.04, depth=0.02, score=1.5,
                     candidates=[GraspCandidate(pose=pose(0.1 * k), width=0.03 + k * 1e-3, depth=0.01,
                                                score=1.0 - k / 10) for k in range(3)])
    best.pose.header.stamp, best.pose.header.frame_id, best.pose.pose = stamp, "world", pose(0.0)
    event = RunEvent(kind=RunEvent.ANSWER, request="start", detail="policy all", stage="", success=True,
                     message="picked and holding\ncandidate #0", cloud_stamp=stamp, has_grasp=True,
                     grasp=pose(0.5), width=0.031)
    event.header.stamp, event.header.frame_id = stamp_from_ns(45 * S), "world"
    tf = TransformStamped(child_frame_id="panda_link1")
    tf.header.stamp, tf.header.frame_id = stamp, "panda_link0"
    tf.transform.translation.z, tf.transform.rotation.w = 0.333, 1.0
    js = JointState(name=["panda_joint1", "panda_joint2"], position=[0.1, -0.2], velocity=[0.0, 1e-3], effort=[])
    js.header.stamp = stamp
    traj = JointTrajectory(joint_names=["a", "b"], points=[
        JointTrajectoryPoint(positions=[0.0, 1.0], velocities=[0.5, 0.5], time_from_start=Time(sec=1, nanosec=5))])
    markers = MarkerArray(markers=[Marker(ns="path", id=3, type=Marker.LINE_STRIP, action=Marker.ADD,
                                          points=[Point(x=1.0), Point(y=2.0)])])
    return {"/tf": TFMessage(transforms=[tf]), "/tf_static": TFMessage(transforms=[tf]),
            "/robot_description": String(data="<robot name='panda'/>"), "/joint_states": js,
            CLOUD: small_cloud(42 * S + 7), "/best_grasp": best, "/grasp_poses": markers,
            "/grasp_run/planned_path": markers, "/panda_arm_controller/joint_trajectory": traj,
            "/grasp_run/events": event}


def assert_same(ours, theirs, where: str = "") -> None:
    """An rclpy message equals a rosbags one, field by field (arrays by value)."""
    if hasattr(ours, "get_fields_and_field_types"):
        for name in ours.get_fields_and_field_types():
            assert_same(getattr(ours, name), getattr(theirs, name), f"{where}.{name}")
    elif isinstance(ours, (list, tuple)) and ours and hasattr(ours[0], "get_fields_and_field_types"):
        assert len(ours) == len(theirs), where
        for k, (a, b) in enumerate(zip(ours, theirs)):
            assert_same(a, b, f"{where}[{k}]")
    elif isinstance(ours, (list, tuple, np.ndarray)) or hasattr(ours, "tolist"):
        assert np.array_equal(np.asarray(ours), np.asarray(theirs)), where
    elif isinstance(ours, float):
        assert math.isclose(ours, theirs, rel_tol=1e-6) or ours == theirs, where
    else:
        assert ours == theirs, where


WRITTEN: dict[str, bytes] = {}   # what the bag fixture wrote last (CDR padding bytes vary per call)


@pytest.fixture
def bag(tmp_path) -> Path:
    writer = BagWriter(tmp_path / "run", ABSOLUTE)
    for k, (topic, msg) in enumerate(real_messages().items()):
        WRITTEN[topic] = bytes(serialize_message(msg))
        writer.write(topic, (100 + k) * S, WRITTEN[topic])
    writer.close()
    return tmp_path / "run"


def test_real_messages_read_back_equal_field_by_field(bag):
    sent = real_messages()
    got = list(read_recording(bag))
    assert [r.topic for r in got] == list(sent)
    assert [r.log_time_ns for r in got] == [(100 + k) * S for k in range(len(sent))]
    for rec in got:
        assert rec.msgtype == next(t.msgtype for t in ABSOLUTE if t.name == rec.topic)
        assert rec.data == WRITTEN[rec.topic]
        assert_same(sent[rec.topic], deserialize(rec), rec.topic)
    assert list(read_recording(bag / "run.mcap", topics=["/best_grasp"]))[0].topic == "/best_grasp"


def test_metadata_lists_every_topic_with_its_count_and_type_hash(bag):
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run.mcap"] and info["message_count"] == len(ABSOLUTE)
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == {t.name for t in ABSOLUTE}
    assert all(t["message_count"] == 1 for t in topics.values())
    # the hashes rosidl generated for this project's types, so `ros2 bag play` matches them
    share = Path(sys.prefix) / "share"
    for t in topics.values():
        meta = t["topic_metadata"]
        generated = share / meta["type"].split("/")[0] / "msg" / (meta["type"].split("/")[-1] + ".json")
        if generated.is_file():
            hashes = json.loads(generated.read_text())["type_hashes"]
            assert meta["type_description_hash"] == hashes[0]["hash_string"], meta["type"]
    assert {s.topic: s.count for s in summarize(bag)} == {t.name: 1 for t in ABSOLUTE}


def test_latched_topics_are_offered_transient_local(bag):
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for t in info["topics_with_message_count"]:
        meta = t["topic_metadata"]
        [qos] = meta["offered_qos_profiles"]
        assert qos["reliability"] == "reliable" and qos["history"] == "keep_last", meta["name"]
        assert qos["durability"] == ("transient_local" if meta["name"] in LATCHED else "volatile"), meta["name"]
        if meta["name"] in LATCHED:
            assert qos["depth"] == 1
    # the MCAP channels carry the same profiles (what rosbag2's MCAP storage plays back from)
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:
        durable = {c.topic for c in reader.connections
                   if c.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"}
    assert durable == LATCHED


def mcap_chunks(path: Path) -> list[tuple[str, int, int]]:
    """(compression, compressed size, uncompressed size) of each chunk record of an MCAP file."""
    data = path.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n"
    pos, chunks = 8, []
    while pos < len(data) - 8:
        op, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        body = pos + 9
        if op == 0x06:
            uncompressed = struct.unpack_from("<Q", data, body + 16)[0]
            n = struct.unpack_from("<I", data, body + 28)[0]
            compression = data[body + 32: body + 32 + n].decode()
            size = struct.unpack_from("<Q", data, body + 32 + n)[0]
            chunks.append((compression, size, uncompressed))
        pos = body + length
    return chunks


def test_chunks_are_zstd_compressed(tmp_path):
    writer = BagWriter(tmp_path / "z", ABSOLUTE)
    for k in range(2000):
        js = JointState(name=[f"panda_joint{j}" for j in range(1, 10)], position=[0.1 * k] * 9)
        writer.write("/joint_states", k * S // 60, serialize_message(js))
    writer.close()
    chunks = mcap_chunks(tmp_path / "z" / "z.mcap")
    assert chunks and all(c == "zstd" for c, _, _ in chunks)
    assert sum(s for _, s, _ in chunks) < 0.5 * sum(u for _, _, u in chunks)
    assert len(list(read_recording(tmp_path / "z"))) == 2000


def test_the_table_records_the_run_never_the_ground_truth():
    assert {t.name for t in RECORDED_TOPICS} == {
        names.TF, names.TF_STATIC, names.ROBOT_DESCRIPTION, names.JOINT_STATES, names.CLOUD, names.BEST_GRASP,
        names.GRASP_MARKERS, names.PLANNED_PATH, names.ARM_TRAJECTORY, names.EVENTS}
    assert not any(t.name.startswith(("sim/", "/sim/")) for t in RECORDED_TOPICS)
    store = typestore()
    assert all(t.msgtype in store.fielddefs for t in RECORDED_TOPICS)


def test_an_existing_bag_is_never_overwritten(bag):
    from rosbags.rosbag2 import WriterError
    with pytest.raises(WriterError, match="exists"):
        BagWriter(bag, ABSOLUTE)
