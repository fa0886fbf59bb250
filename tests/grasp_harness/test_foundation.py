"""Foundation: messages, a BestGrasp between processes, the ament layout, clean teardown."""

import importlib.util
import os
import subprocess
import sys

import pytest
from launch_fixtures import REPO_ROOT, group_members

from ros_common.qos import latched

PEER = "tests/support/best_grasp_peer.py"


def load_peer():
    spec = importlib.util.spec_from_file_location("best_grasp_peer", REPO_ROOT / PEER)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_messages_import():
    from grasp_interfaces.msg import BestGrasp, GraspCandidate, SimObject, SimObjects
    from grasp_interfaces.srv import RemoveObject, ResetScene

    fields = BestGrasp.get_fields_and_field_types()
    assert fields == {"pose": "geometry_msgs/PoseStamped", "width": "float", "depth": "float",
                      "score": "float", "candidates": "sequence<grasp_interfaces/GraspCandidate>"}
    assert set(GraspCandidate.get_fields_and_field_types()) == {"pose", "width", "depth", "score"}
    assert ResetScene.Request().world == "" and RemoveObject.Response().success is False
    assert SimObjects().objects == [] and SimObject().shape == ""


def assert_same_best_grasp(got, want):
    assert got.pose.header.frame_id == want.pose.header.frame_id
    assert (got.pose.header.stamp.sec, got.pose.header.stamp.nanosec) == \
        (want.pose.header.stamp.sec, want.pose.header.stamp.nanosec)
    assert got.pose.pose == want.pose.pose
    for name in ("width", "depth", "score"):
        assert getattr(got, name) == pytest.approx(getattr(want, name), abs=1e-7)
    assert len(got.candidates) == len(want.candidates) == 10
    for g, w in zip(got.candidates, want.candidates):
        assert g.pose == w.pose
        for name in ("width", "depth", "score"):
            assert getattr(g, name) == pytest.approx(getattr(w, name), abs=1e-7)


@pytest.mark.ros
def test_best_grasp_crosses_two_processes(launch, ros):
    from grasp_interfaces.msg import BestGrasp

    launch("talker", [PEER, "talker"], ready_topic="/peer/best_grasp")
    launch("relay", [PEER, "relay"], ready_topic="/peer/best_grasp_echo")
    got = ros.wait_for_message(BestGrasp, "/peer/best_grasp_echo", timeout_s=20, qos=latched())
    assert_same_best_grasp(got, load_peer().make_best_grasp())


@pytest.mark.ros
def test_stop_leaves_no_process_in_the_group(launch):
    spawner = launch("spawner", [PEER, "spawner"], ready_topic="/spawner_alive")
    assert len(group_members(spawner.pgid)) >= 2, "the spawner should have a child"
    rc = spawner.stop()
    assert rc is not None
    assert group_members(spawner.pgid) == []


@pytest.mark.ros
def test_trigger_cli_prints_the_answer(launch):
    launch("trigger", [PEER, "trigger"], ready_service="/test/trigger")
    out = subprocess.run([sys.executable, "-m", "grasp_run.trigger_cli", "/test/trigger",
                          "--timeout", "20"], capture_output=True, text=True, timeout=60,
                         cwd=REPO_ROOT, env=os.environ)
    assert out.returncode == 0, out.stderr
    assert "success: True" in out.stdout and "message: triggered" in out.stdout


def test_trigger_cli_reports_a_missing_service():
    out = subprocess.run([sys.executable, "-m", "grasp_run.trigger_cli", "/no/such/service",
                          "--wait", "1"], capture_output=True, text=True, timeout=60,
                         cwd=REPO_ROOT, env=os.environ)
    assert out.returncode == 2
    assert "/no/such/service not available" in out.stderr


def test_ament_layout_for_each_existing_node():
    spec = importlib.util.spec_from_file_location(
        "install_ament_index", REPO_ROOT / "scripts" / "install_ament_index.py")
    layout = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(layout)
    prefix = os.path.realpath(sys.prefix)
    nodes = layout.existing_nodes()
    for pkg, exes in nodes.items():
        assert os.path.isfile(f"{prefix}/share/ament_index/resource_index/packages/{pkg}"), pkg
        assert os.path.isfile(f"{prefix}/share/{pkg}/package.xml"), pkg
        for exe in exes:
            path = f"{prefix}/lib/{pkg}/{exe}"
            assert os.path.isfile(path) and os.access(path, os.X_OK), path
    missing = {pkg for pkg in layout.NODES if pkg not in nodes}
    for pkg in missing:
        assert not os.path.exists(f"{prefix}/share/ament_index/resource_index/packages/{pkg}")


LAUNCHER = """
import sys, time
from pathlib import Path
from grasp_harness.processes import NodeProcess
import os
node = NodeProcess("orphan", [sys.argv[1], "trigger"], Path(sys.argv[2]), dict(os.environ)).start()
print(node.pgid, flush=True)
time.sleep(120)
"""


def _runs_python(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            argv0 = f.read().split(b"\0")[0].decode()
    except OSError:
        return False
    return "python" in os.path.basename(argv0)


@pytest.mark.ros
@pytest.mark.parametrize("kill_when", ["at_once", "once_python_runs"])
def test_a_node_dies_with_its_crashed_launcher(tmp_path, kill_when):
    from launch_fixtures import wait_until

    launcher = subprocess.Popen([sys.executable, "-c", LAUNCHER, PEER, str(tmp_path / "o.log")],
                                cwd=REPO_ROOT, env=os.environ, stdout=subprocess.PIPE, text=True)
    try:
        pgid = int(launcher.stdout.readline())
        # "at_once" kills the launcher while the child may still be before setpriv's prctl:
        # the parent check must then stop the node (without it, 2 of 8 such runs left one)
        if kill_when == "once_python_runs":
            assert wait_until(lambda: _runs_python(pgid), 10.0)
        launcher.kill()  # no teardown runs: the parent-death signal must take the node down
        launcher.wait(timeout=10)
        assert wait_until(lambda: group_members(pgid) == [], 15.0), \
            f"node group {pgid} outlived its launcher: {group_members(pgid)}"
    finally:
        launcher.kill()


def test_a_node_whose_launcher_is_gone_does_not_start():
    from grasp_harness.processes import ORPHANED_AT_START, _die_with_parent

    if not _die_with_parent(os.getpid()):
        pytest.skip("no setpriv on this machine")
    node = [sys.executable, "-c", "print('started')"]
    ok = subprocess.run(_die_with_parent(os.getpid()) + node, capture_output=True, text=True, timeout=30)
    assert (ok.returncode, ok.stdout) == (0, "started\n")
    # pid 1 stands for any launcher other than our parent: one that died and left us reparented
    gone = subprocess.run(_die_with_parent(1) + node, capture_output=True, text=True, timeout=30)
    assert gone.returncode == ORPHANED_AT_START and gone.stdout == ""
    assert "launcher 1 exited before this node started" in gone.stderr
