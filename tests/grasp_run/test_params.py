"""Executor parameters: the YAML file lists every one with the code's defaults; validation."""

from dataclasses import fields

import pytest
import yaml

from grasp_run.params import DEFAULT_PARAMS_FILE, ExecutorParams, load_params
from ros_common.params import ParameterError, from_values, live_names, spec_of

UNITS = ("_m", "_rad", "_s", "_n", "_hz")


def test_yaml_matches_defaults():
    assert load_params() == ExecutorParams()
    block = yaml.safe_load(DEFAULT_PARAMS_FILE.read_text())["/**"]["ros__parameters"]
    assert {f.name for f in fields(ExecutorParams)} <= set(block)


def test_every_parameter_is_described_with_its_unit():
    for f in fields(ExecutorParams):
        spec = spec_of(f)
        assert spec.description, f.name
        if f.type == "float":
            assert f.name.endswith(UNITS) or spec.unit, f"{f.name}: no unit"


@pytest.mark.parametrize("name, value", [
    ("lift_height_m", "abc"), ("lift_height_m", -0.1), ("approach_dist_m", -0.01),
    ("width_scan_r_step", 0.0), ("depth_backoff_step_m", 0.0), ("max_candidates", 0),
    ("width_min_points", 2.5), ("velocity_scale", 1.5), ("grip_accept_wider", "false"),
    ("width_scan_r_max", 0.01), ("traj_dt_s", float("inf")), ("snapshot_dir", 3),
])
def test_invalid_values_are_refused_by_name(name, value):
    with pytest.raises(ParameterError) as err:
        from_values(ExecutorParams, {name: value})
    assert list(err.value.problems) == [name], err.value


def test_ints_are_accepted_for_floats():
    assert from_values(ExecutorParams, {"lift_height_m": 1}).lift_height_m == 1.0


def test_a_bad_file_is_refused(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    lift_height_m: -0.2\n    max_candidates: 0\n")
    with pytest.raises(ParameterError) as err:
        load_params(f)
    assert set(err.value.problems) == {"lift_height_m", "max_candidates"}


def test_live_parameters_are_those_read_per_run():
    live = live_names(ExecutorParams)
    assert {"lift_height_m", "approach_dist_m", "width_plateau_tol", "max_candidates",
            "grip_tolerance_outer_m", "snapshot_dir"} <= live
    # built into the IK solver, the robot's collision model or the buffers at startup
    assert not live & {"ik_rng_seed", "ik_max_iter", "table_z_m", "collision_voxel_m",
                       "free_plan_verify_step_m", "cloud_buffer_size", "joint_state_buffer_s"}
