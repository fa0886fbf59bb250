"""Turns a run's MCAP recording back into pictures: each pick's frozen cloud with its grasps.

    python scripts/replay_recording.py out/demo-.../recording
    python scripts/replay_recording.py out/demo-.../recording/recording.mcap --pictures out/replay

Prints a table of the recorded topics (messages, serialized size, span of log time) and
one line per pick: for each answer of a pick (grasp_run/pick goal or /grasp_run/start) that
froze a cloud, the recorded cloud with that stamp is placed in the world frame by the
recorded TF at its stamp and drawn with the BestGrasp candidates of the same stamp
(pickN_grasps.png, as the demo's roundN_grasps.png), the chosen candidate named.
"""

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scipy.spatial.transform import Rotation  # noqa: E402

from grasp_view.recording import bag_size_bytes, deserialize, read_recording, summarize, tf_buffer  # noqa: E402
from graspnet_ros.grasp_rows import make_rows  # noqa: E402
from graspnet_ros.pictures import render_grasps_png  # noqa: E402
from ros_common import names  # noqa: E402
from ros_common.cloud import cloud_to_xyz  # noqa: E402
from ros_common.transforms import transform_points  # noqa: E402

ANSWER = 2          # grasp_interfaces/msg/RunEvent ANSWER
TF_WINDOW_NS = 2_000_000_000   # TF read around each frozen cloud's stamp [ns]


@dataclass
class Pick:
    request: str
    success: bool
    stage: str
    cloud_stamp_ns: int
    grasp_xyz: np.ndarray | None     # the chosen candidate's contact point, when one was chosen
    best: object | None = None       # the BestGrasp of the cloud's stamp (rosbags message)


def stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def topic_named(summary, relative: str) -> str | None:
    """The recorded topic for a ros_common.names entry (the bag may hold a namespace)."""
    found = [s.topic for s in summary if s.topic == "/" + relative.lstrip("/")
             or s.topic.endswith("/" + relative.lstrip("/"))]
    return found[0] if found else None


def print_summary(bag: Path, summary) -> None:
    print(f"{'topic':<42} {'type':<38} {'msgs':>7} {'MB':>8} {'span s':>8}")
    for s in summary:
        print(f"{s.topic:<42} {s.msgtype:<38} {s.count:>7} {s.bytes / 1e6:>8.2f} "
              f"{(s.last_ns - s.first_ns) * 1e-9:>8.1f}")
    print(f"{bag}: {bag_size_bytes(bag) / 1e6:.1f} MB on disk, "
          f"{sum(s.bytes for s in summary) / 1e6:.1f} MB serialized")


def find_picks(bag: Path, events: str, best_topic: str) -> list[Pick]:
    """The answers of picks that froze a cloud, with the BestGrasp of that cloud's stamp."""
    picks, best_by_stamp = [], {}
    for rec in read_recording(bag, topics=[events, best_topic]):
        msg = deserialize(rec)
        if rec.topic == best_topic:
            best_by_stamp[stamp_ns(msg.pose.header.stamp)] = msg
        elif msg.kind == ANSWER and msg.request in ("pick", "start") and stamp_ns(msg.cloud_stamp):
            p = msg.grasp.position
            picks.append(Pick(msg.request, bool(msg.success), msg.stage, stamp_ns(msg.cloud_stamp),
                              np.array([p.x, p.y, p.z]) if msg.has_grasp else None))
    for pick in picks:
        pick.best = best_by_stamp.get(pick.cloud_stamp_ns)
    return picks


def candidate_rows(best) -> np.ndarray:
    """(K, 17) grasp rows of a BestGrasp's candidates."""
    c = best.candidates
    q = np.array([[x.pose.orientation.x, x.pose.orientation.y, x.pose.orientation.z, x.pose.orientation.w]
                  for x in c]).reshape(-1, 4)
    t = np.array([[x.pose.position.x, x.pose.position.y, x.pose.position.z] for x in c]).reshape(-1, 3)
    R = Rotation.from_quat(q).as_matrix() if len(c) else np.zeros((0, 3, 3))
    return make_rows([x.score for x in c], [x.width for x in c], [x.depth for x in c], R, t)


def clouds_in_world(bag: Path, cloud_topic: str, stamps: set[int], world: str) -> dict[int, np.ndarray]:
    """stamp -> (N, 3) world points of the recorded clouds with those stamps."""
    clouds, tf = {}, []
    near = lambda t: any(abs(t - s) <= TF_WINDOW_NS for s in stamps)
    for rec in read_recording(bag, topics=[cloud_topic, names.TF, names.TF_STATIC]):
        if rec.topic == cloud_topic:
            msg = deserialize(rec)
            if stamp_ns(msg.header.stamp) in stamps:
                clouds[stamp_ns(msg.header.stamp)] = msg
        elif rec.topic == names.TF_STATIC or near(_first_stamp(rec)):
            tf.append(rec)
    buffer = tf_buffer(tf)
    return {s: transform_points(cloud_to_xyz(msg), buffer.lookup(world, msg.header.frame_id.lstrip("/"), s))
            for s, msg in clouds.items()}


def _first_stamp(rec) -> int:
    transforms = deserialize(rec).transforms
    return stamp_ns(transforms[0].header.stamp) if len(transforms) else 0


def chosen_index(pick: Pick) -> int | None:
    if pick.grasp_xyz is None or pick.best is None or not len(pick.best.candidates):
        return None
    t = np.array([[x.pose.position.x, x.pose.position.y, x.pose.position.z] for x in pick.best.candidates])
    return int(np.argmin(np.linalg.norm(t - pick.grasp_xyz, axis=1)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path, help="the bag directory or its .mcap file")
    parser.add_argument("--pictures", type=Path, default=None, help="write pickN_grasps.png here")
    parser.add_argument("--world-frame", default="world")
    args = parser.parse_args()
    bag = args.recording.parent if args.recording.suffix == ".mcap" else args.recording
    summary = summarize(bag)
    print_summary(bag, summary)
    events, best_topic = topic_named(summary, names.EVENTS), topic_named(summary, names.BEST_GRASP)
    picks = find_picks(bag, events, best_topic) if events and best_topic else []
    print(f"{len(picks)} pick(s) with a frozen cloud")
    if not picks:
        return 0
    cloud_topic = topic_named(summary, names.CLOUD)
    clouds = clouds_in_world(bag, cloud_topic, {p.cloud_stamp_ns for p in picks}, args.world_frame) \
        if cloud_topic else {}
    missing = 0
    for k, pick in enumerate(picks, 1):
        chosen = chosen_index(pick)
        what = (f"pick {k}: {pick.request} {'succeeded' if pick.success else 'failed at ' + (pick.stage or '?')}, "
                f"cloud {pick.cloud_stamp_ns * 1e-9:.3f} s, "
                f"{len(pick.best.candidates) if pick.best else 'no'} candidates"
                + (f", #{chosen} chosen" if chosen is not None else ""))
        cloud = clouds.get(pick.cloud_stamp_ns)
        if cloud is None or pick.best is None:
            missing += 1
            print(f"{what}: {'cloud' if cloud is None else 'BestGrasp'} not in the recording")
            continue
        print(f"{what}; {len(cloud)} points")
        if args.pictures:
            args.pictures.mkdir(parents=True, exist_ok=True)
            path = render_grasps_png(
                cloud, candidate_rows(pick.best), args.pictures / f"pick{k}_grasps.png",
                title=f"pick {k}: frozen cloud (world) and {len(pick.best.candidates)} candidates; "
                      + (f"#{chosen} chosen" if chosen is not None else "none chosen"),
                top_k=len(pick.best.candidates))
            print(f"picture: {path}")
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
