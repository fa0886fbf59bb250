"""run_node refuses to start beside a running namesake (an orphan of an earlier start)."""

import os
import subprocess
import sys
import time

import pytest
from launch_fixtures import REPO_ROOT, wait_log, wait_until

from ros_common import names
from ros_common.node_main import EXIT_DUPLICATE
from ros_common.process_guard import (
    ALLOW_DUPLICATE_ENV,
    DUPLICATE_WAIT_ENV,
    NAMESAKE_ANSWER_S,
    namesake_answer_s,
)

SIM = ["-m", "panda_sim.sim_node", "--ros-args", "-p", "camera_rate_hz:=0.0"]
# Longer than Fast DDS's default participant lease (20 s): a sim an earlier test stopped
# abruptly (the die-with-parent tests) stays in the graph until its lease runs out.
GHOST_LEASE_S = 30.0


def test_a_longer_duplicate_wait_also_gives_the_namesake_longer_to_answer(monkeypatch):
    monkeypatch.delenv(DUPLICATE_WAIT_ENV, raising=False)
    assert namesake_answer_s() == NAMESAKE_ANSWER_S
    monkeypatch.setenv(DUPLICATE_WAIT_ENV, "15")
    assert namesake_answer_s() == 15.0
    monkeypatch.setenv(DUPLICATE_WAIT_ENV, "1")     # a short look keeps the answer's minimum
    assert namesake_answer_s() == NAMESAKE_ANSWER_S


@pytest.fixture
def no_sim_in_graph(ros):
    """Waits until no /panda_sim is in the graph, so the namesake a test finds is its own."""
    def sims() -> int:
        return sum(1 for n in ros.node.get_node_names_and_namespaces() if n[0] == "panda_sim")
    assert wait_until(lambda: sims() == 0, GHOST_LEASE_S), "a panda_sim is still in the graph"


@pytest.mark.ros
def test_a_second_node_of_the_same_name_exits_2_naming_it_unless_allowed(no_sim_in_graph, launch):
    launch("sim", SIM, ready_topic=names.JOINT_STATES, env={ALLOW_DUPLICATE_ENV: ""})
    # A long look and a long wait for the answer: under a full test run on 2 cores discovery
    # of the first sim took over 3 s, and once so did matching its parameter service.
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
def test_a_namesake_in_another_namespace_is_no_duplicate(no_sim_in_graph, launch):
    launch("sim", SIM, ready_topic=names.JOINT_STATES)
    launch("sim_ns", SIM + ["-r", "__ns:=/other"], ready_topic="/other/" + names.JOINT_STATES)


# A node named panda_sim that is in the graph but never spins: it answers nothing, as a
# process that died without leaving the graph would not.
SILENT_NAMESAKE = ("import time, rclpy\n"
                   "rclpy.init()\n"
                   "node = rclpy.create_node('panda_sim')\n"
                   "print('up', flush=True)\n"
                   "time.sleep(600)\n")


@pytest.mark.ros
def test_a_namesake_that_does_not_answer_is_warned_about_and_the_node_starts(no_sim_in_graph, ros,
                                                                             launch, tmp_path):
    silent = subprocess.Popen([sys.executable, "-c", SILENT_NAMESAKE], cwd=REPO_ROOT,
                              stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert silent.stdout.readline() == "up\n"
        assert wait_until(lambda: ("panda_sim", "/") in ros.node.get_node_names_and_namespaces(), 30.0)
        sim = launch("sim", SIM, ready_topic=names.JOINT_STATES,
                     env={ALLOW_DUPLICATE_ENV: "", DUPLICATE_WAIT_ENV: "15"})
        # its publishers exist before it looks for namesakes: the verdict is in the log
        # after the 15 s it gives the silent one to answer
        wait_log(sim, "names another /panda_sim, but it did not answer within 15 s", 45.0)
        time.sleep(1.0)
        assert sim.running() and "FATAL" not in sim.log_path.read_text(), sim.log_tail()
    finally:
        os.killpg(silent.pid, 9)
        silent.wait()
