"""One clutter round on the whole stack: the record says what was picked and what was left,
and the benchmark's per-round callback sees each round as it ends."""

import math
from pathlib import Path

import pytest

from grasp_harness.clutter_rounds import run_sets
from grasp_harness.pick_stack import StackOptions


@pytest.mark.ros
def test_a_round_records_the_objects_it_left_and_reports_as_it_goes(tmp_path: Path,
                                                                   session_environment):
    # random weights: whatever they do (pick, fail or find nothing), every object must end
    # up either removed or listed as left
    opts = StackOptions(world="clutter", seed=3, objects=2, random_weights=True)
    seen: list[int] = []
    results, left_behind = run_sets(opts, tmp_path, [("packed", "packed", 2)], rounds=1,
                                    first_seed=3, detections=1, looks=0,
                                    on_round=lambda rs: seen.append(len(rs["packed"])))
    assert left_behind == [], f"processes left behind by {left_behind}"
    assert seen == [1]
    (r,) = results["packed"]
    assert r["seed"] == 3 and r["objects"] == 2
    picked = {a["object"] for a in r["attempts"] if a["success"]}
    left = {o["name"] for o in r["left"]}
    assert r["removed"] + len(left) == 2 and not picked & left, r
    assert all(o["shape"] in ("box", "cylinder", "mesh") and math.isfinite(o["top_z_m"])
               for o in r["left"]), r["left"]
