"""A 1280x720 colour cloud (29.5 MB) crosses processes whole through Fast DDS shared memory.

A publisher process (this file run as a script) sends the cloud 5 times, 1 s apart, with the
camera's QoS (reliable, depth 1: panda_sim) to a best-effort depth-1 subscriber in the test
process (the detector's QoS), while two busy-loop processes take the CPU as inference does
(with them a 16 MB segment let 7 of 15 through). Each must arrive whole: its layout and a
digest of its bytes.
Both processes load config/fastdds.xml through FASTRTPS_DEFAULT_PROFILES_FILE (env.sh and
grasp_harness.processes.ros_environment set it); the publisher's mapped shared-memory segment
proves the profile was read. The cost, printed: one segment of segment_size per process.

    python tests/ros_common/test_cloud_transport.py publish COUNT PERIOD_S
"""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

TOPIC = "/cloud_transport_test/points"
HEIGHT, WIDTH = 720, 1280
POINT_STEP = 32            # x, y, z, rgb float32 padded to 32 bytes (as RealSense drivers do)
CLOUD_BYTES = HEIGHT * WIDTH * POINT_STEP       # 29,491,200
COUNT, PERIOD_S = 5, 1.0
BUSY = 2                   # busy-loop processes beside the two ends
PROFILE = Path(__file__).resolve().parents[2] / "config" / "fastdds.xml"


def big_cloud(seq: int):
    """The seq-th test cloud: a 1280x720 organized x, y, z, rgb cloud, 32 bytes per point."""
    from ros_common.cloud import xyz_to_cloud

    v, u = np.mgrid[0:HEIGHT, 0:WIDTH]
    z = 0.8 + 0.001 * seq + 0.0001 * ((u + v) % 97)
    pts = np.stack([(u - WIDTH / 2) * z / 900.0, (v - HEIGHT / 2) * z / 900.0, z], axis=-1)
    msg = xyz_to_cloud(pts.reshape(-1, 3), f"camera_optical_frame_{seq}",
                       organized=(HEIGHT, WIDTH), extra_fields=("rgb",), point_pad=16)
    assert len(msg.data) == CLOUD_BYTES
    return msg


def _publish(count: int, period_s: float) -> int:
    import rclpy
    from sensor_msgs.msg import PointCloud2

    from ros_common.qos import reliable

    rclpy.init()
    node = rclpy.create_node("cloud_transport_publisher")
    pub = node.create_publisher(PointCloud2, TOPIC, reliable(1))
    clouds = [big_cloud(seq) for seq in range(count)]
    deadline = time.monotonic() + 60.0
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            print("no subscriber", flush=True)
            return 1
        time.sleep(0.1)
    time.sleep(1.0)                     # discovery of the other side settles
    print(f"matched; publishing {count} clouds of {CLOUD_BYTES} bytes", flush=True)
    for seq, msg in enumerate(clouds):
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
        print(f"published {seq} at {time.time():.3f}", flush=True)
        time.sleep(period_s)
    print("done", flush=True)
    time.sleep(120.0)                   # until the test stops us (its segment stays mapped)
    return 0


def shm_segments(pid: int) -> dict[str, tuple[int, int]]:
    """Fast DDS shared-memory segments a process maps: name -> (size, resident) in bytes."""
    out, name = {}, None
    for line in Path(f"/proc/{pid}/smaps").read_text().splitlines():
        head = re.match(r"^[0-9a-f]+-[0-9a-f]+ \S+ \S+ \S+ \S+\s*(.*)$", line)
        if head:
            path = head.group(1)
            name = path if "/dev/shm/fastrtps_" in path and not path.endswith("_el") else None
            continue
        if name and line.startswith(("Size:", "Rss:")):
            kb = int(line.split()[1]) * 1024
            size, rss = out.get(name, (0, 0))
            out[name] = (size + kb, rss) if line.startswith("Size:") else (size, rss + kb)
    return out


def segment_size() -> int:
    return int(re.search(r"<segment_size>(\d+)</segment_size>", PROFILE.read_text()).group(1))


@pytest.mark.ros
def test_a_30_mb_colour_cloud_arrives_whole_five_times(ros, tmp_path):
    from launch_fixtures import NodeProcess, wait_log
    from sensor_msgs.msg import PointCloud2

    from ros_common.qos import best_effort
    from ros_common.stamps import ns_from_stamp

    assert os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(PROFILE), \
        "tests must run with the repository's Fast DDS profile (scripts/env.sh)"
    assert segment_size() >= 2 * CLOUD_BYTES, "a segment must hold the cloud with room to spare"
    expected = {f"camera_optical_frame_{s}": hashlib.sha1(bytes(big_cloud(s).data)).hexdigest()
                for s in range(COUNT)}
    got, lock = [], threading.Lock()

    def on_cloud(msg):
        arrived = time.time()
        data = bytes(msg.data)
        with lock:
            got.append((msg.header.frame_id, arrived - ns_from_stamp(msg.header.stamp) * 1e-9,
                        len(data), (msg.height, msg.width, msg.point_step, msg.row_step),
                        hashlib.sha1(data).hexdigest()))

    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(BUSY)]
    sub = ros.node.create_subscription(PointCloud2, TOPIC, on_cloud, best_effort(1))
    pub = NodeProcess("cloud_publisher", [__file__, "publish", str(COUNT), str(PERIOD_S)],
                      tmp_path / "publisher.log", dict(os.environ)).start()
    try:
        wait_log(pub, r"^done$", 120)
        deadline = time.monotonic() + 10.0
        while len(got) < COUNT and time.monotonic() < deadline:
            time.sleep(0.1)
        segments = shm_segments(pub.pid)
        own = shm_segments(os.getpid())
    finally:
        pub.stop()
        for b in busy:
            b.kill()
            b.wait()
        ros.node.destroy_subscription(sub)
    whole = [g for g in got if g[2] == CLOUD_BYTES and g[4] == expected.get(g[0])
             and g[3] == (HEIGHT, WIDTH, POINT_STEP, WIDTH * POINT_STEP)]
    latencies = sorted(g[1] for g in whole)
    print(f"\n{len(whole)} of {COUNT} clouds of {CLOUD_BYTES / 1e6:.1f} MB arrived whole "
          f"({len(got)} arrived); latency publish -> subscriber callback, bytes copied: "
          + ", ".join(f"{x * 1e3:.0f} ms" for x in latencies))
    for who, segs in (("publisher", segments), ("test process", own)):
        print(f"{who}: " + "; ".join(f"{Path(n).name} {s / 2**20:.0f} MiB mapped, "
                                    f"{r / 2**20:.1f} MiB resident" for n, (s, r) in segs.items()))
    assert len(whole) == COUNT, f"arrived: {[(g[0], g[2]) for g in got]}\n{pub.log_tail()}"
    # the publisher read config/fastdds.xml: its segment has the profile's size (plus Fast
    # DDS's bookkeeping, about 5 %)
    assert any(segment_size() <= s <= 1.1 * segment_size() for s, _ in segments.values()), \
        segments


if __name__ == "__main__" and len(sys.argv) == 4 and sys.argv[1] == "publish":
    sys.exit(_publish(int(sys.argv[2]), float(sys.argv[3])))
