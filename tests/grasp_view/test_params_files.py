"""The viewer's and the recorder's parameter files list every parameter with the code's default."""

from dataclasses import fields

import pytest
import yaml
from launch_fixtures import REPO_ROOT

from grasp_view.recorder_node import RecorderParams
from grasp_view.viewer_node import ViewerParams
from ros_common.params import spec_of


@pytest.mark.parametrize("params, file", [(ViewerParams, "viewer_params.yaml"),
                                          (RecorderParams, "recorder_params.yaml")])
def test_the_file_lists_every_parameter_with_its_default(params, file):
    block = yaml.safe_load((REPO_ROOT / "config" / file).read_text())["/**"]["ros__parameters"]
    assert set(block) == {f.name for f in fields(params)}
    defaults = params()
    for f in fields(params):
        assert block[f.name] == getattr(defaults, f.name), f.name
        assert spec_of(f).description, f.name
