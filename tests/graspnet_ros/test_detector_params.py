"""Detector parameters: the defaults, the YAML file, refusal naming the parameter, live ones."""

from dataclasses import fields
from pathlib import Path

import pytest
import yaml

from graspnet_ros.detector_params import DetectorParams, shared_values
from graspnet_ros.grasp_detector import DetectorConfig
from graspnet_ros.weights import detector_config
from ros_common.params import ParameterError, defaults, from_values, live_names, load_yaml_params

YAML = Path(__file__).resolve().parents[2] / "config" / "graspnet_params.yaml"


def test_defaults():
    p = from_values(DetectorParams, {})
    assert (p.num_point, p.voxel_size, p.top_k, p.rate_hz) == (20000, 0.005, 10, 1.0)
    assert (p.run_collision, p.collision_voxel_size, p.collision_thresh, p.approach_dist) == \
        (True, 0.01, 0.01, 0.05)
    assert (p.collision_model, p.hand_voxel_size, p.hand_max_points) == ("panda", 0.005, 0)
    assert p.crop_lower == (-0.10, -0.35, 0.19) and p.crop_upper == (0.80, 0.35, 0.60)
    assert p.checkpoint_path == "models/graspnet_panda.tar" and p.allow_random_weights is False


def test_yaml_file_lists_every_parameter_with_the_defaults():
    params = yaml.safe_load(YAML.read_text())["/**"]["ros__parameters"]
    assert params == defaults(DetectorParams)
    assert load_yaml_params(DetectorParams, YAML) == DetectorParams()


def test_ints_are_accepted_for_floats():
    p = from_values(DetectorParams, {"rate_hz": 2, "crop_x_min": 0})
    assert p.rate_hz == 2.0 and isinstance(p.rate_hz, float) and p.crop_x_min == 0.0


@pytest.mark.parametrize("name, value", [
    ("num_point", 100), ("num_point", 2048.5), ("top_k", 0), ("rate_hz", 0.0),
    ("rate_hz", float("nan")), ("voxel_size", -0.001), ("collision_voxel_size", 0.0),
    ("run_collision", "yes"), ("allow_random_weights", 1), ("device", "gpu"),
    ("checkpoint_path", " "), ("joint_state_tolerance_s", 0.0), ("seed", -1),
    ("crop_z_max", 0.10), ("top_k", True), ("top_k", "abc"), ("collision_model", "vgn"),
    ("hand_max_points", -1), ("hand_voxel_size", -0.005), ("min_object_height", -0.01),
    ("support_z", 0.10), ("support_z", 0.60), ("max_range_m", 0.0), ("max_range_m", 0.01),
    ("min_range_m", -0.1), ("max_out_of_range_share", 1.5), ("support_plane_tolerance_m", -1.0),
])
def test_invalid_values_are_refused_by_name(name, value):
    with pytest.raises(ParameterError) as err:
        from_values(DetectorParams, {name: value})
    assert name in err.value.problems and name in str(err.value)


def test_all_problems_are_listed_at_once():
    with pytest.raises(ParameterError) as err:
        from_values(DetectorParams, {"top_k": -1, "rate_hz": -1.0})
    assert set(err.value.problems) == {"top_k", "rate_hz"}


def test_live_parameters_are_those_read_per_cycle():
    assert live_names(DetectorParams) == {
        "top_k", "rate_hz", "crop_x_min", "crop_x_max", "crop_y_min", "crop_y_max",
        "crop_z_min", "crop_z_max", "support_z", "min_object_height", "joint_state_tolerance_s",
        "tf_tolerance_s", "min_range_m", "max_range_m", "max_out_of_range_share",
        "support_plane_tolerance_m", "fuse_views"}
    # of them, the detector's own config reads top_k and min_object_height per detection
    assert set(shared_values(DetectorConfig, DetectorParams(), live_names(DetectorParams))) == \
        {"top_k", "min_object_height"}


def test_the_detector_config_takes_every_shared_parameter_by_name():
    p = DetectorParams(num_point=4096, top_k=3, collision_model="graspnet", torch_threads=2,
                       min_object_height=0.0, seed=5)
    cfg = detector_config(p, None)
    shared = {f.name for f in fields(DetectorConfig)} & {f.name for f in fields(DetectorParams)}
    assert {n for n in shared if getattr(cfg, n) != getattr(p, n)} == {"checkpoint_path"}
    assert cfg.checkpoint_path is None and cfg.num_threads == 2
    assert cfg.allow_random_weights is False     # only with allow_random_weights
