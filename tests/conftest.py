"""Session-wide test setup: a private ROS domain, the `launch` and `ros` fixtures."""

import os
from pathlib import Path

import pytest
from launch_fixtures import NodeProcess, RosProbe, claim_domain_id, group_members, ros_environment, wait_ready

_domain_lock = None
_probe: RosProbe | None = None   # the session's probe, once a test asked for it


def pytest_configure(config):
    # Every process of this session (the probe and each launched node) joins one domain
    # that no other session on the machine uses, so tests never hear foreign DDS traffic.
    global _domain_lock
    domain, _domain_lock = claim_domain_id()
    os.environ.update(ros_environment(domain))


@pytest.fixture(scope="session", autouse=True)
def _attached_viewer(tmp_path_factory):
    """GRASPNET_ROS_TEST_VIEWER=1: the browser view (and a headless Chromium showing it)
    watches the whole session, to show that attaching it changes no test's outcome."""
    if os.environ.get("GRASPNET_ROS_TEST_VIEWER") != "1":
        yield None
        return
    import re

    from launch_fixtures import wait_log

    from grasp_harness.browser import HeadlessBrowser, chromium_path

    log = tmp_path_factory.mktemp("viewer") / "grasp_viewer.log"
    # its own node name: the viewer tests start a grasp_viewer of their own
    viewer = NodeProcess("grasp_viewer", ["-m", "grasp_view.viewer_node", "--ros-args", "-p", "port:=0",
                                          "-r", "__node:=attached_viewer"], log, dict(os.environ)).start()
    url = re.search(r"open (http://\S+)", wait_log(viewer, r"viewer: open http://", 60)).group(1)
    browser = HeadlessBrowser() if chromium_path() else None
    if browser is not None:
        browser.open(url)
    yield viewer
    if browser is not None:
        browser.stop()
    viewer.stop()


@pytest.fixture(scope="session")
def ros():
    global _probe
    _probe = RosProbe()
    yield _probe
    _probe.shutdown()
    _probe = None


@pytest.fixture(autouse=True, scope="module")
def _forget_probe_entities():
    """After each test module, the probe's publishers and subscriptions go: a latched
    publisher left alive would hand its last message to the next module's nodes."""
    yield
    if _probe is not None:
        _probe.forget()


@pytest.fixture
def session_environment():
    """PickStack.start() writes its own private ROS domain into os.environ; the nodes that
    later tests launch must join this session's domain again."""
    saved = dict(os.environ)
    yield
    os.environ.clear()
    os.environ.update(saved)


@pytest.fixture
def launch(request, ros, tmp_path):
    """launch(name, argv, ready_topic=None, ready_service=None, timeout_s=60, env=None)."""
    started: list[NodeProcess] = []
    request.node._launched_nodes = started

    def _launch(name: str, argv: list[str], ready_topic: str | None = None,
                ready_service: str | None = None, timeout_s: float = 60.0,
                env: dict[str, str] | None = None) -> NodeProcess:
        full_env = dict(os.environ, **(env or {}))
        node = NodeProcess(name, list(argv), Path(tmp_path) / f"{name}.log", full_env).start()
        started.append(node)
        wait_ready(node, ros, ready_topic, ready_service, timeout_s)
        return node

    yield _launch
    survivors = {}
    for node in reversed(started):
        node.stop()
        if group_members(node.pgid):
            survivors[node.name] = group_members(node.pgid)
    assert not survivors, f"processes left behind after teardown: {survivors}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.failed:
        for node in getattr(item, "_launched_nodes", []):
            report.sections.append((f"log of node '{node.name}' ({node.log_path})",
                                    node.log_tail(80)))
