"""The demo end to end with the shipped weights: it picks, reports, judges and cleans up."""

import os
import subprocess
import sys

import pytest
from launch_fixtures import REPO_ROOT


@pytest.mark.ros
@pytest.mark.slow
def test_demo_picks_with_the_shipped_weights_and_leaves_nothing(tmp_path):
    out = subprocess.run([sys.executable, "scripts/demo.py", "--out", str(tmp_path)],
                         cwd=REPO_ROOT, env=os.environ, capture_output=True, text=True,
                         timeout=600)
    text = out.stdout + out.stderr
    assert "round 1: 3 object(s) on the table" in text, text
    # The shipped weights pick the first object of this scene at the first attempt: round 1
    # must pick, by the simulator's ground truth.
    round1 = text.split("round 1:")[1].split("round 2:")[0]
    assert "/grasp_run/start -> picked" in round1 and "lifted and held" in round1, text
    assert out.returncode == (0 if "table clear" in text else 1), text
    assert "processes left behind" not in text, text
    for name in ("panda_sim.log", "detector.log", "executor.log", "round1_grasps.png"):
        assert (tmp_path / name).is_file(), f"{name} missing\n{text}"
    assert list((tmp_path / "snapshots").glob("snapshot_*.npz")), text


@pytest.mark.ros
def test_demo_names_the_missing_weights(tmp_path):
    out = subprocess.run([sys.executable, "scripts/demo.py", "--checkpoint",
                          str(tmp_path / "none.tar"), "--out", str(tmp_path)], cwd=REPO_ROOT,
                         env=os.environ, capture_output=True, text=True, timeout=300)
    assert out.returncode == 1
    assert "GraspNet checkpoint not found" in out.stdout, out.stdout + out.stderr


def _live(pid: int) -> bool:
    try:
        stat = open(f"/proc/{pid}/stat").read()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2] != "Z"


@pytest.mark.ros
def test_ctrl_c_stops_the_nodes_prints_the_rounds_and_exits_130(tmp_path):
    """With --view: the page it names is served; Ctrl-C still stops every node, and the
    recording is closed (readable)."""
    import re
    import signal
    import time
    import urllib.request

    from launch_fixtures import group_members, wait_until

    from grasp_view.recording import read_recording

    demo = subprocess.Popen([sys.executable, "scripts/demo.py", "--random-weights", "--view", "--view-port", "0",
                             "--out", str(tmp_path)],
                            cwd=REPO_ROOT, env=dict(os.environ, PYTHONUNBUFFERED="1"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    lines = []
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            line = demo.stdout.readline()
            if not line:
                break
            lines.append(line)
            if line.startswith("round 1:"):   # the whole stack is up and a round is on
                break
        assert lines and lines[-1].startswith("round 1:"), "".join(lines) + demo.stderr.read()
        url = re.search(r"the live view: open (http://\S+) in a browser", "".join(lines)).group(1)
        with urllib.request.urlopen(url, timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read(2000).lower()
        demo.send_signal(signal.SIGINT)           # what Ctrl-C sends the demo (its nodes have groups of their own)
        out, err = demo.communicate(timeout=120)
    finally:
        if demo.poll() is None:
            os.killpg(demo.pid, signal.SIGKILL)
    text = "".join(lines) + out
    assert demo.returncode == 130, text + err
    assert "Traceback" not in err and "Traceback" not in out, err
    assert "demo: picked 0 object(s) []; stopped: interrupted (Ctrl-C)" in text, text
    assert "processes left behind" not in text, text
    node_groups = [int(pid) for pid in re.findall(r"started \S+ +pid (\d+)", text)]
    assert len(node_groups) == 5, text      # the recorder, the three nodes, the viewer
    assert "demo: recording" in text and any(r.topic == "/joint_states" for r in read_recording(tmp_path / "recording"))
    assert wait_until(lambda: not any(group_members(g) for g in [demo.pid, *node_groups]), 5.0), \
        {g: group_members(g) for g in [demo.pid, *node_groups]}
    assert not any(_live(g) for g in node_groups)
