"""Replayable snapshots: save what was screened, load it back, screen again, draw it."""

import json

import numpy as np
from PIL import Image

from grasp_harness import scenes
from grasp_harness.run_pictures import render_run_pictures
from grasp_run.snapshot import Snapshot
from grasp_run.snapshot_file import decisions_of, load_snapshot, save_snapshot
from tests.grasp_run.conftest import top_candidate


def test_saved_snapshot_replays_to_the_same_decisions(planner, seed_cloud, tmp_path):
    q0 = planner.kin.config.observation_q
    cands = [top_candidate((0.62, 0.25), 0.10, score=2.0),            # empty air: no width
             top_candidate(scenes.CUBE50["center"], 0.05, (1, 0, 0), score=1.0)]
    snap = Snapshot(seed_cloud, q0, cands, ("a note",))
    result = planner.select_candidate(snap)
    path = save_snapshot(tmp_path / "s.npz", snap, result, stamp_ns=123)

    loaded, recorded = load_snapshot(path)
    assert recorded["stamp_ns"] == 123 and recorded["notes"] == ["a note"]
    assert recorded["selected"] == 1 and recorded["records"][0]["stage"] == "width"
    assert np.allclose(loaded.cloud_world, seed_cloud, atol=1e-6)  # stored as float32
    assert np.array_equal(loaded.q_start, q0)
    for a, b in zip(loaded.candidates, cands):
        assert np.array_equal(a.R, b.R) and np.array_equal(a.t, b.t)
        assert (a.depth_m, a.width_net_m, a.score) == (b.depth_m, b.width_net_m, b.score)

    again = planner.select_candidate(loaded)
    strip = lambda d: [(r["index"], r["stage"]) for r in d["records"]]  # noqa: E731
    assert strip(decisions_of(again)) == strip(recorded)
    w_then = recorded["records"][1]["width"]["width_m"]
    assert abs(again.selection.width_m - w_then) < 1e-6
    json.dumps(recorded)  # plain data all the way down

    pictures = render_run_pictures(loaded, recorded, tmp_path / "pics", "s")
    assert [p.name for p in pictures] == ["s_grasps.png", "s_width_scans.png"]
    for p in pictures:
        with Image.open(p) as im:
            assert im.width > 400 and im.height > 300


def test_replay_script_runs_todays_detector_on_a_snapshot(planner, seed_cloud, tmp_path):
    """`replay_snapshot.py --detect`: the snapshot's cloud through the shipped detector, its
    grasps printed in the world frame (the seed scene's objects stand on the table)."""
    import subprocess
    import sys
    from pathlib import Path

    snap = Snapshot(seed_cloud, planner.kin.config.observation_q,
                    [top_candidate(scenes.CUBE50["center"], 0.05, (1, 0, 0))], ())
    path = save_snapshot(tmp_path / "s.npz", snap, planner.select_candidate(snap), stamp_ns=1)
    repo = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "scripts/replay_snapshot.py", str(path), "--detect"],
                         cwd=repo, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "weights loaded" in out.stdout and "detector: points in" in out.stdout, out.stdout
    grasps = [line for line in out.stdout.splitlines() if line.startswith("  grasp #")]
    assert grasps, out.stdout
    z = [float(line.split(" at [")[1].split("]")[0].split(", ")[2]) for line in grasps]
    assert all(scenes.TABLE_Z < v < scenes.TABLE_Z + 0.1 for v in z), grasps
