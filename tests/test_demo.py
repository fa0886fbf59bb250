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
