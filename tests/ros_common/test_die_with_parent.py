"""`ros2 run`'s wrappers die with their launcher (ros_common.process_guard.die_with_parent).

`ros2 run` is not installed here: a python parent that starts the wrapper as its child, as
`ros2 run` does, stands in for it; it is SIGKILLed, so nothing is passed on to the node.
"""

import importlib.util
import os
import subprocess
import sys
import time

import pytest
from launch_fixtures import REPO_ROOT, wait_until

from ros_common.process_guard import EXIT_ORPHANED

# The stand-in launcher: runs argv[1:] as its child, prints the child's pid, waits.
LAUNCHER = ("import subprocess, sys, time\n"
            "p = subprocess.Popen(sys.argv[1:])\n"
            "print(p.pid, flush=True)\n"
            "time.sleep(600)\n")


def _alive(pid: int) -> bool:
    try:
        stat = open(f"/proc/{pid}/stat").read()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2] != "Z"


@pytest.fixture(scope="module")
def wrappers(tmp_path_factory):
    spec = importlib.util.spec_from_file_location(
        "install_ament_index", REPO_ROOT / "scripts" / "install_ament_index.py")
    layout = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(layout)
    prefix = tmp_path_factory.mktemp("prefix")
    layout.install(prefix, sys.executable)
    return prefix / "lib"


def _launch(command, log):
    launcher = subprocess.Popen([sys.executable, "-c", LAUNCHER, *command], cwd=REPO_ROOT,
                                env=os.environ, stdout=subprocess.PIPE, stderr=log, text=True,
                                start_new_session=True)
    return launcher, int(launcher.stdout.readline())


def _exit_latency(node_pid: int, launcher) -> float:
    launcher.kill()
    launcher.wait()
    t0 = time.monotonic()
    wait_until(lambda: not _alive(node_pid), 10.0, period_s=0.01)
    return time.monotonic() - t0


@pytest.mark.ros
def test_a_running_node_exits_within_2_s_of_its_launchers_death(wrappers, tmp_path):
    log = tmp_path / "sim.log"
    with open(log, "w") as f:
        launcher, node = _launch([str(wrappers / "panda_sim" / "sim"), "--ros-args",
                                  "-p", "camera_rate_hz:=0.0"], f)
    try:
        assert wait_until(lambda: "panda_sim: world" in log.read_text(), 60.0), log.read_text()
        latency = _exit_latency(node, launcher)
        assert not _alive(node), f"the node outlived its launcher by 10 s:\n{log.read_text()}"
        assert latency < 2.0, latency
        assert "Traceback" not in log.read_text(), log.read_text()
    finally:
        launcher.kill()
        if _alive(node):
            os.kill(node, 9)


@pytest.mark.ros
def test_a_node_starting_while_its_launcher_dies_exits_within_2_s(wrappers, tmp_path):
    with open(tmp_path / "sim.log", "w") as f:
        launcher, node = _launch([str(wrappers / "panda_sim" / "sim")], f)
    try:
        assert _exit_latency(node, launcher) < 2.0
    finally:
        if _alive(node):
            os.kill(node, 9)


def test_a_wrapper_whose_launcher_is_already_gone_does_not_start(wrappers, tmp_path):
    # the launcher dies while its child (sh) waits; the wrapper then starts under init
    log = tmp_path / "sim.log"
    with open(log, "w") as f:
        launcher, sh = _launch(["/bin/sh", "-c", f'sleep 0.5; exec {wrappers / "panda_sim" / "sim"}'], f)
        launcher.kill()
        launcher.wait()
    # (its status goes to init: the message says it took the EXIT_ORPHANED branch)
    assert wait_until(lambda: not _alive(sh), 20.0), log.read_text()
    assert "launcher (now gone) exited before this node started; not starting it" in log.read_text()


def test_die_with_parent_refuses_a_parent_that_is_not_the_one_recorded():
    out = subprocess.run([sys.executable, "-c", "import os\nfrom ros_common.process_guard import die_with_parent\n"
                          "die_with_parent(os.getppid() + 100000)\nprint('started')"],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == EXIT_ORPHANED and out.stdout == "", out
    assert "exited before this node started" in out.stderr
    ok = subprocess.run([sys.executable, "-c", "import os\nfrom ros_common.process_guard import die_with_parent\n"
                         "die_with_parent(os.getppid())\nprint('started')"],
                        cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)
    assert (ok.returncode, ok.stdout) == (0, "started\n"), ok


def test_the_console_scripts_do_not_die_with_their_parent():
    from importlib.metadata import entry_points

    scripts = {e.name: e.value for e in entry_points(group="console_scripts") if e.value.startswith(
        ("panda_sim", "graspnet_ros", "grasp_run"))}
    assert scripts["panda-sim"] == "panda_sim.sim_node:main"   # main(), not the wrapper's die_with_parent
    for module in ("panda_sim.sim_node", "graspnet_ros.detector_node", "grasp_run.executor_node"):
        source = importlib.util.find_spec(module).origin
        assert "die_with_parent" not in open(source).read(), module
