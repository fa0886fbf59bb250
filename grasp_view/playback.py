"""Plays a recording in the browser view: a time slider, play/pause and speed, no ROS graph.

    grasp-viewer --recording out/demo-X/recording [--port 8080] [--speed 1]

The scene at time t is what the live view would have shown then: the robot at the last
joint state, the last cloud (placed by the recorded TF at its stamp), the last grasps, hand
path and executor events. Messages are deserialised with rclpy's own type support.
"""

from __future__ import annotations

import argparse
import bisect
import time
from pathlib import Path

import viser
from grasp_interfaces.msg import RunEvent
from rclpy.serialization import deserialize_message

from grasp_view.recording import message_class, read_recording
from grasp_view.scene import StackScene
from grasp_view.stack_view import StackView
from ros_common import names
from ros_common.tf_buffer import TfBuffer
from ros_common.tf_listener import store_tf_message

# Topics drawn, by their recorded (absolute) names.
CLOUD, TF, TF_STATIC = "/" + names.CLOUD, names.TF, names.TF_STATIC
ROBOT = "/" + names.ROBOT_DESCRIPTION
DRAWN = {"/" + names.JOINT_STATES, "/" + names.BEST_GRASP, "/" + names.PLANNED_PATH}
EVENTS = "/" + names.EVENTS
TF_HISTORY_S = 5.0    # TF replayed before a seek target, besides that of the cloud shown
PLAY_STEP_S = 0.1     # wall time between two frames while playing


class Recording:
    """A recording's messages in log-time order, held serialized (about the bag's size in
    memory) and deserialised when shown."""

    def __init__(self, path: Path):
        records = list(read_recording(path))
        self.times = [r.log_time_ns for r in records]
        self.items = [(r.topic, r.msgtype, r.data) for r in records]
        self.start_ns = self.times[0] if self.times else 0
        self.duration_s = (self.times[-1] - self.start_ns) * 1e-9 if self.times else 0.0

    def message(self, i: int):
        _, msgtype, data = self.items[i]
        return deserialize_message(data, message_class(msgtype))

    def index_at(self, t_s: float) -> int:
        """Index of the first message after t_s seconds from the start."""
        return bisect.bisect_right(self.times, self.start_ns + int(t_s * 1e9))


class Player:
    """Draws the recording at a chosen time through a StackView."""

    def __init__(self, recording: Recording, view: StackView):
        self.rec, self.view = recording, view
        self.shown: dict[str, object] = {}     # what is drawn: topic -> message index
        # the executor's answers, found once: show() would otherwise deserialise every event per frame
        self.answers = [i for i, (topic, _, _) in enumerate(recording.items)
                        if topic == EVENTS and recording.message(i).kind == RunEvent.ANSWER]
        for i, (topic, _, _) in enumerate(recording.items):   # latched: once, at load
            if topic == TF_STATIC:
                view.on_tf(recording.message(i), static=True)
            elif topic == ROBOT and not view.robot_loaded:
                view.on_robot_description(recording.message(i))

    def show(self, t_s: float) -> None:
        """The scene as it was t_s seconds into the recording."""
        end = self.rec.index_at(t_s)
        last: dict[str, int] = {}
        for i in range(end):
            last[self.rec.items[i][0]] = i
        k = bisect.bisect_left(self.answers, end)
        answer = self.answers[k - 1] if k else None
        cloud = last.get(CLOUD)
        t_from = self.rec.times[end - 1] - int(TF_HISTORY_S * 1e9) if end else 0
        if cloud is not None:
            t_from = min(t_from, self.rec.times[cloud] - int(1e9))
        self.view.tf.clear()     # straight into the buffer: the live view's short TF queue is for live clouds
        for i, (topic, _, _) in enumerate(self.rec.items[:end]):
            if topic == TF_STATIC or (topic == TF and self.rec.times[i] >= t_from):
                store_tf_message(self.view.tf, self.rec.message(i), static=topic == TF_STATIC)
        for topic, i in last.items():
            if topic in DRAWN and self.shown.get(topic) != i:
                self._draw(topic, self.rec.message(i))
                self.shown[topic] = i
        if cloud is not None and self.shown.get(CLOUD) != cloud:
            self.view.on_cloud(self.rec.message(cloud))
            self.shown[CLOUD] = cloud
        events = (answer, last.get(EVENTS))
        if self.shown.get("events") != events:   # the last answer, then what followed it
            self.view.scene.show_chosen(None, None)
            for i in dict.fromkeys(e for e in events if e is not None):
                self.view.on_event(self.rec.message(i))
            self.shown["events"] = events

    def _draw(self, topic: str, msg) -> None:
        if topic == "/" + names.JOINT_STATES:
            self.view.on_joint_state(msg)
        elif topic == "/" + names.BEST_GRASP:
            self.view.on_best_grasp(msg)
        else:
            self.view.on_planned_path(msg)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="grasp-viewer --recording", description=__doc__.splitlines()[0])
    parser.add_argument("--recording", type=Path, required=True, help="a recording folder (rosbag2 MCAP)")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=8080)
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed (1 = as recorded)")
    parser.add_argument("--at", type=float, default=0.0, help="start at this many seconds into the recording")
    args, _ = parser.parse_known_args(argv)
    if not args.recording.exists():
        print(f"grasp-viewer: no recording at {args.recording}")
        return 2
    rec = Recording(args.recording)
    server = viser.ViserServer(host=args.host, port=args.port, verbose=False)
    player = Player(rec, StackView(StackScene(server, f"recording: {args.recording}"),
                                   tf_buffer=TfBuffer(cache_s=TF_HISTORY_S + 30.0)))
    start_s = min(max(args.at, 0.0), rec.duration_s)
    slider = server.gui.add_slider("time [s]", 0.0, max(rec.duration_s, 0.1), 0.1, start_s)
    playing = server.gui.add_checkbox("play", False)
    speed = server.gui.add_number("speed", args.speed, min=0.1, max=20.0, step=0.1)
    slider.on_update(lambda _: player.show(slider.value))
    player.show(start_s)
    print(f"grasp-viewer: {len(rec.times)} messages over {rec.duration_s:.1f} s; open "
          f"http://{'localhost' if args.host == '127.0.0.1' else args.host}:{server.get_port()}/", flush=True)
    try:
        while True:
            time.sleep(PLAY_STEP_S)
            if playing.value:
                slider.value = min(slider.value + PLAY_STEP_S * speed.value, slider.max)
    except KeyboardInterrupt:
        server.stop()
        return 0
