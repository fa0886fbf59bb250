"""Detector parameters: seed §4-4 defaults, the YAML file, refusal naming the parameter."""

from pathlib import Path

import pytest
import yaml

from graspnet_ros.detector_params import (DetectorParams, ParameterError, defaults,
                                          params_from_values)

YAML = Path(__file__).resolve().parents[2] / "config" / "graspnet_params.yaml"


def test_defaults_are_the_seed_values():
    p = params_from_values({})
    assert (p.num_point, p.voxel_size, p.top_k, p.rate_hz) == (20000, 0.005, 10, 1.0)
    assert (p.run_collision, p.collision_voxel_size, p.collision_thresh, p.approach_dist) == \
        (True, 0.01, 0.01, 0.05)
    assert (p.collision_model, p.hand_voxel_size, p.hand_max_points) == ("panda", 0.005, 0)
    assert p.crop_lower == (-0.10, -0.35, 0.19) and p.crop_upper == (0.80, 0.35, 0.60)
    assert p.checkpoint_path == "models/graspnet_panda.tar" and p.allow_random_weights is False


def test_yaml_file_lists_every_parameter_with_the_defaults():
    params = yaml.safe_load(YAML.read_text())["/**"]["ros__parameters"]
    assert params == defaults()
    assert params_from_values(params) == DetectorParams()


def test_ints_are_accepted_for_floats():
    p = params_from_values({"rate_hz": 2, "crop_x_min": 0})
    assert p.rate_hz == 2.0 and isinstance(p.rate_hz, float) and p.crop_x_min == 0.0


@pytest.mark.parametrize("name, value", [
    ("num_point", 100), ("num_point", 2048.5), ("top_k", 0), ("rate_hz", 0.0),
    ("rate_hz", float("nan")), ("voxel_size", -0.001), ("collision_voxel_size", 0.0),
    ("run_collision", "yes"), ("allow_random_weights", 1), ("device", "gpu"),
    ("checkpoint_path", " "), ("joint_state_tolerance_s", 0.0), ("seed", -1),
    ("crop_z_max", 0.10), ("top_k", True), ("collision_model", "vgn"),
    ("hand_max_points", -1), ("hand_voxel_size", -0.005), ("min_object_height", -0.01),
    ("support_z", 0.10), ("support_z", 0.60),
])
def test_invalid_values_are_refused_by_name(name, value):
    with pytest.raises(ParameterError) as err:
        params_from_values({name: value})
    assert name in err.value.problems and name in str(err.value)


def test_all_problems_are_listed_at_once():
    with pytest.raises(ParameterError) as err:
        params_from_values({"top_k": -1, "rate_hz": -1.0})
    assert set(err.value.problems) == {"top_k", "rate_hz"}
