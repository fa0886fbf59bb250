"""The clutter-removal summary and the failure line kept per attempt (no nodes needed)."""

import pytest

from grasp_harness.clutter_rounds import failure_line, merge_rounds, summarize


def test_failure_line_is_the_line_saying_why():
    msg = ("WARNING: the cloud of the BestGrasp is no longer buffered\n"
           "failed: CLOSE: closed on nothing: opening 20.0 mm (gripper opened)\n"
           "candidate #0 (score 1.000); width measured 40.0 mm")
    assert failure_line(msg).startswith("failed: CLOSE: closed on nothing")
    assert failure_line("no feasible candidate: tried 3 of 3\n#0 ...").startswith("no feasible")
    assert failure_line("") == ""
    no_grasp = ("no grasp from a fresh cloud within 20 s at each of: the pose the arm was in\n"
                "the detector's last reason: the detector found no grasp in 900 cropped points")
    assert failure_line(no_grasp).startswith("the detector's last reason: the detector found")


def test_gsr_and_dr_count_attempts_and_objects():
    ok = {"success": True, "stage": "picked", "seconds": 10.0}
    bad = {"success": False, "stage": "close", "seconds": 8.0}
    retried = {"success": True, "stage": "picked", "seconds": 30.0, "detections": 3}
    none = {"success": False, "stage": "no_grasp", "seconds": 30.0}
    rounds = [{"objects": 3, "removed": 2, "attempts": [ok, bad, retried, bad, bad]},
              {"objects": 2, "removed": 2, "attempts": [ok, ok]},
              {"objects": 1, "removed": 0, "attempts": [none]}]
    s = summarize(rounds)
    assert s["attempts"] == 7 and s["successes"] == 4
    assert abs(s["GSR"] - 4 / 7) < 1e-9 and abs(s["DR"] - 4 / 6) < 1e-9
    # no grasp found: the round ends without an attempt, counted apart
    assert s["rounds_ended_no_grasp"] == 1 and abs(s["GSR_with_no_grasp"] - 4 / 8) < 1e-9
    assert s["failures_by_stage"] == {"close": 3} and s["seconds_per_attempt_median"] == 10.0
    assert s["refusals_retried"] == 2  # the two refused detections before the third picked


def test_objects_are_counted_by_height_band_and_family_with_how_their_round_ended():
    from grasp_harness.clutter_rounds import family_of, height_band

    assert family_of("mesh_eval_03_rand812") == "mesh_eval" and family_of("plate_00") == "plate"
    assert family_of("lying_cylinder_12") == "lying_cylinder" and family_of("odd") == "odd"
    assert [height_band(h) for h in (0.012, 0.02, 0.039, 0.08)] == \
        ["< 20 mm", "20-40 mm", "20-40 mm", "> 40 mm"]
    ok = {"success": True, "stage": "picked", "seconds": 10.0}
    none = {"success": False, "stage": "no_grasp", "seconds": 30.0}
    close = {"success": False, "stage": "close", "seconds": 8.0}

    def placed(name, h):
        return {"name": name, "family": family_of(name), "shape": "box", "height_m": h}
    rounds = [
        {"objects": 1, "removed": 0, "attempts": [none], "placed": [placed("plate_00", 0.012)],
         "left": [{"name": "plate_00"}]},
        {"objects": 1, "removed": 1, "attempts": [close, ok], "placed": [placed("plate_00", 0.015)],
         "left": []},
        {"objects": 2, "removed": 1, "attempts": [ok, close, close],
         "placed": [placed("box_00", 0.05), placed("plate_01", 0.01)], "left": [{"name": "plate_01"}]}]
    flat = summarize(rounds)["by_height"]["< 20 mm"]
    assert (flat["objects"], flat["picked"]) == (3, 1)
    assert flat["left_when"] == {"no grasp": 1, "two failures": 1}
    # the first attempt of a one-object round belongs to its object; clutter rounds' do not
    assert (flat["alone"], flat["alone_first_attempt"]) == (2, 0)
    assert flat["alone_failed_at"] == {"no_grasp": 1, "close": 1}
    by_family = summarize(rounds)["by_family"]
    assert set(by_family) == {"box", "plate"} and by_family["box"]["picked_share"] == 1.0


class ScriptedStack:
    """The PickStack calls run_round makes, answered from a script: a failing arm reset
    cannot be caused on demand in the real stack, so the round's bookkeeping is checked here."""

    def __init__(self, resets, picks):
        self.resets, self.picks, self.left = list(resets), list(picks), ["a", "b"]

    def reset_scene(self, *args):
        pass

    def objects(self):
        from types import SimpleNamespace
        return [SimpleNamespace(name=n, shape="box", top_z=0.25) for n in self.left]

    def reset_arm(self):
        return self.resets.pop(0)

    def pick(self, detections, looks):
        from grasp_harness.pick_stack import Attempt
        ok = self.picks.pop(0)
        return Attempt(ok, "picked" if ok else "close", "" if ok else "failed: CLOSE: closed on nothing",
                       object_name=self.left[0], seconds=1.0, detections=1)

    def remove(self, name):
        self.left.remove(name)


def test_a_failed_arm_reset_ends_the_round_and_is_counted_apart():
    from grasp_harness.clutter_rounds import run_round

    # the reset after the first pick fails: no attempt is made from where the arm was left
    r = run_round(ScriptedStack([(True, ""), (False, "no /joint_states received yet")], [True, True]),
                  "pile", 2, 7)
    assert len(r["attempts"]) == 1 and r["removed"] == 1
    assert r["reset_failed"] == "no /joint_states received yet" and [o["name"] for o in r["left"]] == ["b"]
    fine = run_round(ScriptedStack([(True, "")] * 3, [True, True]), "pile", 2, 8)
    assert fine["reset_failed"] is None and fine["removed"] == 2
    assert summarize([r, fine])["rounds_ended_reset_failed"] == 1
    # a failed first reset: the round makes no attempt at all
    first = run_round(ScriptedStack([(False, "")], []), "pile", 2, 9)
    assert first["attempts"] == [] and first["reset_failed"] == "arm reset failed"


def test_runs_in_seed_chunks_merge_by_arrangement_and_a_seed_twice_is_refused():
    def run(arrangement, seeds):
        return {arrangement: [{"seed": s, "objects": 5, "removed": 5, "attempts": []} for s in seeds]}
    merged = merge_rounds([run("packed", [1, 2]), run("packed", [3]), run("pile", [1])])
    assert [r["seed"] for r in merged["packed"]] == [1, 2, 3] and len(merged["pile"]) == 1
    with pytest.raises(ValueError, match=r"packed seeds \[2\]"):
        merge_rounds([run("packed", [1, 2]), run("packed", [2])])


def test_detector_params_reach_the_detector_command_line_after_the_params_file(tmp_path):
    from grasp_harness.pick_stack import StackOptions, node_commands

    opts = StackOptions(world="clutter", detector_params=("min_object_height:=0.01",))
    cmd = node_commands(opts, tmp_path)["detector"]
    # later -p wins over the yaml: the override must come after --params-file
    assert cmd.index("min_object_height:=0.01") > cmd.index("config/graspnet_params.yaml")
    assert cmd[cmd.index("min_object_height:=0.01") - 1] == "-p"
    assert not any("min_object_height" in a for a in node_commands(StackOptions(), tmp_path)["detector"])
