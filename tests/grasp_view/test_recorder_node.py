"""The recorder in the real stack (sim, detector with the shipped weights, executor): one
pick, then the bag read back: its topics, counts, order, and the very cloud the pick froze."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from launch_fixtures import REPO_ROOT, wait_until
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import PointCloud2

from grasp_harness.pick_stack import PickStack, StackOptions
from grasp_run.snapshot_file import load_snapshot
from grasp_view.recording import deserialize, header_stamp_ns, read_recording, tf_buffer
from ros_common.cloud import cloud_to_xyz
from ros_common.transforms import transform_points

S = 1e9
STAMPED = {"/joint_states": lambda m: m.header.stamp, "/camera/depth/points": lambda m: m.header.stamp,
           "/best_grasp": lambda m: m.pose.header.stamp, "/grasp_run/events": lambda m: m.header.stamp,
           "/tf": lambda m: m.transforms[0].header.stamp}


def ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One judged pick of the pick_place scene with the recorder on; the stack stopped."""
    out = tmp_path_factory.mktemp("recorded_run")
    saved = dict(os.environ)
    stack = PickStack(StackOptions(world="pick_place"), out)
    try:
        stack.start(say=lambda line: None)
        attempt = stack.attempt(grasp_timeout_s=60.0)
    finally:
        left = stack.stop()
        os.environ.clear()
        os.environ.update(saved)
    assert left == [], f"processes left behind by {left}"
    recs = list(read_recording(stack.recording))
    return stack, attempt, recs


@pytest.mark.ros
def test_the_bag_holds_every_topic_of_the_run(run):
    stack, attempt, recs = run
    info = yaml.safe_load((stack.recording / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert sum(counts.values()) == info["message_count"] == len(recs)
    log = (stack.out_dir / "recorder.log").read_text()
    assert "closed" in log, log
    for topic in ("/tf", "/joint_states", "/camera/depth/points", "/best_grasp", "/grasp_poses",
                  "/grasp_run/events"):
        assert counts[topic] > 0, (topic, counts)
    assert counts["/tf_static"] >= 1 and counts["/robot_description"] == 1, counts
    if attempt.stage not in ("no_grasp", "screening"):   # the arm moved
        assert counts["/grasp_run/planned_path"] >= 1, (attempt, counts)
        assert counts["/panda_arm_controller/joint_trajectory"] >= 1, (attempt, counts)
    assert not any(r.topic.startswith("/sim/") for r in recs)


@pytest.mark.ros
def test_every_message_deserialises_in_order_at_the_expected_rates(run):
    _, _, recs = run
    by_topic: dict[str, list] = {}
    for r in recs:
        by_topic.setdefault(r.topic, []).append((r.log_time_ns, deserialize(r)))
    for topic, items in by_topic.items():
        logs = [t for t, _ in items]
        assert logs == sorted(logs), topic
        if topic in STAMPED:
            stamps = [ns(STAMPED[topic](m)) for _, m in items]
            assert stamps == sorted(stamps), topic
    js = [ns(m.header.stamp) for _, m in by_topic["/joint_states"]]
    sim_s = (js[-1] - js[0]) / S
    assert sim_s > 10.0
    # 60 Hz of sim time plus one at each 2 Hz cloud's stamp, every one recorded; TF with each
    assert 0.97 * 60.0 * sim_s - 5 <= len(js) <= 1.03 * 62.0 * sim_s + 5, (len(js), sim_s)
    assert abs(len(by_topic["/tf"]) - len(js)) <= 0.03 * len(js) + 5


@pytest.mark.ros
def test_clouds_follow_the_rule_and_the_frozen_one_is_the_snapshot(run):
    stack, attempt, recs = run
    events = [deserialize(r) for r in recs if r.topic == "/grasp_run/events"]
    frozen = {ns(e.cloud_stamp) for e in events if ns(e.cloud_stamp)}
    assert any(e.kind == e.REQUEST and e.request == "start" for e in events), events
    assert any(e.kind == e.ANSWER and e.request == "start" for e in events), events
    clouds = [r for r in recs if r.topic == "/camera/depth/points"]
    stamps = [header_stamp_ns(r.data) for r in clouds]
    assert frozen and frozen <= set(stamps), (frozen, stamps)
    # besides the frozen ones: one per 10 s of log time, never two within that
    periodic = [r.log_time_ns for r, s in zip(clouds, stamps) if s not in frozen]
    assert all(b - a >= 10 * S for a, b in zip(periodic, periodic[1:])), periodic
    span_s = (recs[-1].log_time_ns - recs[0].log_time_ns) / S
    assert len(periodic) >= span_s // 10 - 1 - len(frozen), (len(periodic), span_s)

    stamp = sorted(frozen)[-1]
    snap, _ = load_snapshot(stack.snapshot_dir / f"snapshot_{stamp}.npz")
    cloud = deserialize_message(next(r.data for r, s in zip(clouds, stamps) if s == stamp), PointCloud2)
    tf = tf_buffer(r for r in recs if r.topic in ("/tf", "/tf_static"))
    pose = tf.lookup("world", cloud.header.frame_id, stamp)
    np.testing.assert_allclose(transform_points(cloud_to_xyz(cloud), pose), snap.cloud_world, atol=1e-6)


@pytest.mark.ros
def test_replay_recording_draws_each_pick_and_prints_the_topics(run, tmp_path):
    stack, _, _ = run
    out = subprocess.run([sys.executable, "scripts/replay_recording.py", str(stack.recording),
                          "--pictures", str(tmp_path)], cwd=REPO_ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "/joint_states" in out.stdout and "1 pick(s) with a frozen cloud" in out.stdout, out.stdout
    assert (tmp_path / "pick1_grasps.png").is_file(), out.stdout


@pytest.mark.ros
def test_sigterm_closes_the_bag_too(launch, tmp_path):
    bag = tmp_path / "bag"
    node = launch("recorder", ["-m", "grasp_view.recorder_node", "--ros-args", "-p", f"output:={bag}",
                               "-p", "delay_s:=0.5"], ready_service="/recorder/get_parameters")
    time.sleep(1.0)
    os.killpg(node.pgid, signal.SIGTERM)
    assert wait_until(lambda: not node.running(), 20.0), node.log_tail()
    assert node.proc.returncode == 0, node.log_tail()
    assert (bag / "metadata.yaml").is_file()
    assert all(r.topic.startswith("/") for r in read_recording(bag))   # readable: closed


@pytest.mark.ros
def test_an_existing_output_is_refused(launch, tmp_path):
    (tmp_path / "bag").mkdir()
    node = launch("recorder", ["-m", "grasp_view.recorder_node", "--ros-args", "-p",
                               f"output:={tmp_path / 'bag'}"])
    assert wait_until(lambda: not node.running(), 30.0)
    assert node.proc.returncode == 1 and "exists already" in node.log_tail(), node.log_tail()


@pytest.mark.ros
def test_the_viewer_plays_the_recording_back(run):
    """The playback shows, at the pick's answer, what the live view showed then: the robot,
    the cloud placed by the recorded TF, the grasps and the chosen candidate."""
    import viser

    from grasp_view.playback import Player, Recording
    from grasp_view.scene import StackScene
    from grasp_view.stack_view import StackView
    from ros_common.tf_buffer import TfBuffer

    stack, attempt, recs = run
    rec = Recording(stack.recording)
    assert len(rec.times) == len(recs) and rec.duration_s > 0
    answer_ns = next(r.log_time_ns for r in recs if r.topic == "/grasp_run/events"
                     and deserialize(r).kind == 2 and deserialize(r).request == "start")
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        view = StackView(StackScene(server, "playback test"), tf_buffer=TfBuffer(cache_s=60.0))
        player = Player(rec, view)
        player.show((answer_ns - rec.start_ns) * 1e-9 + 0.01)
        nodes = set(server.scene._handle_from_node_name)
        assert view.robot_loaded and {"/cloud", "/grasps/best", "/robot"} <= nodes, nodes
        assert "points drawn" in view.scene.stats.content, view.scene.stats.content
        assert "start" in view.scene.answer.content
        if attempt.stage not in ("no_grasp", "screening"):     # a candidate was chosen
            assert "/chosen" in nodes
        player.show(0.0)                                       # back to the start: nothing chosen yet
        assert "/chosen" not in set(server.scene._handle_from_node_name)
    finally:
        server.stop()
