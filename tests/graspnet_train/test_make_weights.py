"""scripts/make_weights.sh end to end at toy size: every step runs, is timed, and leaves
weights the detector loads plus the offline check's figures."""

import json
import os
import subprocess
from pathlib import Path

import pytest

from graspnet_ros.grasp_detector import DetectorConfig, GraspDetector

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_recipe_runs_every_step_and_leaves_loadable_weights(tmp_path):
    data, run = tmp_path / "data", tmp_path / "run"
    env = dict(os.environ, DATA=str(data), RUN=str(run), WORKERS="1", CLUTTER="1", SPARSE="1",
               FLAT="1", VAL="1", EPOCHS="1", DECAY="1", ITERS="2")
    out = subprocess.run([str(REPO / "scripts/make_weights.sh")], env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    steps = [line.split()[0] for line in (run / "recipe_times.txt").read_text().splitlines()]
    assert steps == ["clutter", "sparse", "flat", "val", "train", "total", "check"]
    assert len(list(data.glob("scene_*.npz"))) == 4
    check = json.loads((run / "eval_val.json").read_text())
    assert check["views"] == 8 and check["detector"] is True
    det = GraspDetector(DetectorConfig(checkpoint_path=str(run / "graspnet_panda.tar"), device="cpu"))
    assert det.load_report is not None and not det.uses_random_weights
