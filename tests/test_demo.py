"""The demo's orchestration end to end, on random weights (the picks are not the point)."""

import os
import subprocess
import sys

import pytest

from launch_fixtures import REPO_ROOT


@pytest.mark.ros
@pytest.mark.slow
def test_demo_runs_a_round_reports_and_leaves_nothing(tmp_path):
    out = subprocess.run([sys.executable, "scripts/demo.py", "--random-weights", "--out",
                          str(tmp_path)], cwd=REPO_ROOT, env=os.environ, capture_output=True,
                         text=True, timeout=600)
    text = out.stdout + out.stderr
    # Random weights pick nothing worth counting on: whatever round 1 did, the demo must
    # report it, judge it, and exit 0 only for a clear table.
    assert "round 1: 3 object(s) on the table" in text, text
    assert "/grasp_run/start -> " in text and "demo: picked " in text, text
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
