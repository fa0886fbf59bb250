"""config/grasp_run_params.yaml lists every executor parameter with the code's defaults."""

from dataclasses import fields

import yaml

from grasp_run.params import DEFAULT_PARAMS_FILE, ExecutorParams, load_params


def test_yaml_matches_defaults():
    assert load_params() == ExecutorParams()
    block = yaml.safe_load(DEFAULT_PARAMS_FILE.read_text())["/**"]["ros__parameters"]
    assert {f.name for f in fields(ExecutorParams)} <= set(block)


def test_bool_parameters_read_strings_as_words():
    from grasp_run.params import params_from_dict
    assert params_from_dict({"grip_accept_wider": "false"}).grip_accept_wider is False
    assert params_from_dict({"grip_accept_wider": "True"}).grip_accept_wider is True
    assert params_from_dict({"grip_accept_wider": False}).grip_accept_wider is False
