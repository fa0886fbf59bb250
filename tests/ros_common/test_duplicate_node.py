"""run_node refuses to start beside a running namesake (an orphan of an earlier start)."""

import os
import subprocess
import sys

import pytest
from launch_fixtures import REPO_ROOT

from ros_common import names
from ros_common.node_main import EXIT_DUPLICATE
from ros_common.process_guard import ALLOW_DUPLICATE_ENV, DUPLICATE_WAIT_ENV

SIM = ["-m", "panda_sim.sim_node", "--ros-args", "-p", "camera_rate_hz:=0.0"]


@pytest.mark.ros
def test_a_second_node_of_the_same_name_exits_2_naming_it_unless_allowed(launch):
    launch("sim", SIM, ready_topic=names.JOINT_STATES, env={ALLOW_DUPLICATE_ENV: ""})
    # A long look: under a full test run discovery of the first took more than the 3 s default.
    second = subprocess.run([sys.executable, *SIM], cwd=REPO_ROOT, capture_output=True, text=True,
                            timeout=120, env=dict(os.environ, **{ALLOW_DUPLICATE_ENV: "",
                                                                 DUPLICATE_WAIT_ENV: "15"}))
    text = second.stdout + second.stderr
    assert second.returncode == EXIT_DUPLICATE, text
    assert "a node named /panda_sim already runs in ROS domain" in text, text
    assert f"{ALLOW_DUPLICATE_ENV}=1" in text, text
    # told otherwise, it starts beside it
    launch("sim_again", SIM, ready_topic=names.JOINT_STATES, env={ALLOW_DUPLICATE_ENV: "1"})


@pytest.mark.ros
def test_a_namesake_in_another_namespace_is_no_duplicate(launch):
    launch("sim", SIM, ready_topic=names.JOINT_STATES)
    launch("sim_ns", SIM + ["-r", "__ns:=/other"], ready_topic="/other/" + names.JOINT_STATES)
