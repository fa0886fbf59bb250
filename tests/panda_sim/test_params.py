"""Simulator parameters: the YAML file, the worlds it may name, refusal naming the parameter."""

from pathlib import Path

import pytest
import yaml

from panda_sim.params import SimParams, known_worlds
from panda_sim.world import WORLDS_DIR
from ros_common.params import ParameterError, defaults, from_values, load_yaml_params

YAML = Path(__file__).resolve().parents[2] / "config" / "sim_params.yaml"


def test_yaml_lists_the_defaults():
    block = yaml.safe_load(YAML.read_text())["/**"]["ros__parameters"]
    assert block == {k: v for k, v in defaults(SimParams).items() if k != "worlds_dir"}
    assert load_yaml_params(SimParams, YAML) == SimParams()


def test_known_worlds_are_the_world_files_and_clutter():
    worlds = known_worlds(WORLDS_DIR)
    assert worlds[0] == "clutter" and {"pick_place", "mesh_demo"} <= set(worlds)
    assert "families" not in worlds and "eval_families" not in worlds


def test_an_unknown_world_is_refused_with_the_known_ones():
    with pytest.raises(ParameterError) as err:
        from_values(SimParams, {"world": "nowhere"})
    why = err.value.problems["world"]
    assert "unknown world 'nowhere'" in why and "clutter, mesh_demo, pick_place" in why


def test_a_world_file_path_and_a_worlds_dir(tmp_path):
    (tmp_path / "mine.yaml").write_text("objects: []\n")
    assert from_values(SimParams, {"world": str(tmp_path / "mine.yaml")}).world.endswith("mine.yaml")
    assert from_values(SimParams, {"world": "mine", "worlds_dir": str(tmp_path)}).world == "mine"
    with pytest.raises(ParameterError, match="worlds_dir"):
        from_values(SimParams, {"worlds_dir": str(tmp_path / "none")})


def test_a_clutter_world_draws_from_a_family_list_of_the_worlds_dir():
    for lists in ("families", "eval_families", "flat_families"):
        assert from_values(SimParams, {"world": "clutter", "clutter_families": lists})
    with pytest.raises(ParameterError, match="unknown family list 'pick_place'.*flat_families"):
        from_values(SimParams, {"world": "clutter", "clutter_families": "pick_place"})


@pytest.mark.parametrize("name, value", [
    ("clutter_arrangement", "heap"), ("physics_hz", 0.0), ("camera_width", 0),
    ("camera_far_m", 0.01), ("depth_noise_dropout", 1.5), ("camera_rate_hz", -1.0),
    ("gui", "no"), ("seed", -1), ("camera_max_range_m", 0.05), ("hand_speed_mps", 0.5),
    ("hand_goal_tolerance_m", 0.0), ("hand_stall_timeout_s", -0.1),
])
def test_invalid_values_are_refused_by_name(name, value):
    with pytest.raises(ParameterError) as err:
        from_values(SimParams, {name: value})
    assert list(err.value.problems) == [name], err.value
