"""launch/pick.launch.py: its node table agrees with the harness (grasp_harness.pick_stack) and
with `ros2 run` (scripts/install_ament_index.py), setup installs it where `ros2 launch` looks,
and, where ROS 2's launch is installed, it brings the three nodes up and down."""

import ast
import importlib.util
import os
import sys
import threading
import types
from dataclasses import fields
from pathlib import Path

import pytest
import yaml
from launch_fixtures import REPO_ROOT, wait_until

from grasp_harness.pick_stack import StackOptions, node_commands
from ros_common import names
from ros_common.params import parse_rule_value

NO_LAUNCH = "launch_ros is not installed here: ROS 2's launch is not on PyPI"
SHARE = Path(sys.prefix) / "share" / "graspnet_ros"
HARNESS_OPTIONS = ("world", "seed", "gui", "checkpoint")   # StackOptions fields = launch arguments


def load(path: Path, name: str) -> types.ModuleType:
    """The file as a module, not entered in sys.modules (as `ros2 launch` loads a launch file)."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def pick():
    return load(REPO_ROOT / "launch" / "pick.launch.py", "pick_launch")


def harness_parameters(opts: StackOptions, tmp_path: Path) -> dict[str, dict]:
    """node -> the `-p` rules the harness gives it, as values."""
    out = {}
    for node, argv in node_commands(opts, tmp_path).items():
        rules = [argv[i + 1] for i, a in enumerate(argv) if a == "-p"]
        out[node] = {k: parse_rule_value(v) for k, _, v in (r.partition(":=") for r in rules)}
    return out


def node_name_in(module: str) -> str:
    """The NODE_NAME a node module assigns (read from its source: importing it pulls torch,
    pybullet, pinocchio)."""
    source = Path(importlib.util.find_spec(module).origin).read_text()
    for stmt in ast.parse(source).body:
        if isinstance(stmt, ast.Assign) and [t.id for t in stmt.targets if isinstance(t, ast.Name)] == ["NODE_NAME"]:
            return ast.literal_eval(stmt.value)
    raise AssertionError(f"{module} assigns no NODE_NAME")


def test_the_launch_file_loads_without_ros2_launch(monkeypatch):
    for missing in ("launch", "launch.actions", "launch_ros", "launch_ros.actions", "ament_index_python"):
        monkeypatch.setitem(sys.modules, missing, None)   # importing it raises ImportError
    module = load(REPO_ROOT / "launch" / "pick.launch.py", "pick_launch_bare")
    assert set(module.NODES) == {"panda_sim", "detector", "executor"}
    with pytest.raises(ImportError):
        module.generate_launch_description()


def test_each_node_is_the_module_the_harness_starts_with_its_file_and_name(pick, tmp_path):
    layout = load(REPO_ROOT / "scripts" / "install_ament_index.py", "install_ament_index")
    commands = node_commands(StackOptions(), tmp_path)
    assert set(pick.NODES) == set(commands)
    for node, spec in pick.NODES.items():
        argv = commands[node]
        assert argv[:2] == ["-m", layout.NODES[spec.package][spec.executable]], node
        assert argv[argv.index("--params-file") + 1] == f"config/{spec.params_file}", node
        assert spec.use_sim_time == ("use_sim_time:=true" in argv), node
        assert spec.name == node_name_in(argv[1]), node


@pytest.mark.parametrize("changed", [
    {}, {"world": "clutter"}, {"seed": 3}, {"gui": True}, {"checkpoint": "models/other.tar"},
    {"world": "clutter", "seed": 7, "gui": True, "checkpoint": "/tmp/w.tar"}])
def test_launch_arguments_set_what_the_harness_options_set(pick, tmp_path, changed):
    opts = StackOptions(**changed)
    harness = harness_parameters(opts, tmp_path)
    default = harness_parameters(StackOptions(), tmp_path)
    values = {name: arg.default for name, arg in pick.ARGUMENTS.items()}
    values.update({k: str(v).lower() if isinstance(v, bool) else str(v) for k, v in changed.items()})
    for node, spec in pick.NODES.items():
        launched = pick.node_parameters(spec, values)
        mapped = set(spec.arguments.values())
        assert launched == {k: v for k, v in harness[node].items() if k in mapped}, node
        # every parameter the options change is one a launch argument sets
        moved = {k for k in harness[node].keys() | default[node].keys()
                 if harness[node].get(k) != default[node].get(k)}
        assert moved <= mapped, node


def test_the_harness_overrides_the_launch_leaves_out_are_the_files_values(pick, tmp_path):
    """The harness also passes real_time_factor and clutter_arrangement (its defaults): the
    launch passes nothing for them, so the parameter file's must be the same. snapshot_dir
    is the harness's own output folder (the file's "" keeps snapshots off)."""
    for node, given in harness_parameters(StackOptions(), tmp_path).items():
        spec = pick.NODES[node]
        with open(REPO_ROOT / "config" / spec.params_file) as f:
            in_file = yaml.safe_load(f)["/**"]["ros__parameters"]
        left_out = set(given) - set(spec.arguments.values()) - {"snapshot_dir"}
        assert {k: in_file.get(k) for k in left_out} == {k: given[k] for k in left_out}, node


def test_the_launch_arguments_are_the_harness_options_and_use_sim_time(pick):
    assert set(pick.ARGUMENTS) == {*HARNESS_OPTIONS, "use_sim_time"}
    assert set(HARNESS_OPTIONS) <= {f.name for f in fields(StackOptions)}
    mapped = {arg for spec in pick.NODES.values() for arg in spec.arguments}
    assert mapped == set(pick.ARGUMENTS)


def test_argument_text_is_typed_or_refused(pick):
    assert pick.typed("seed", "12") == 12 and pick.typed("gui", "True") is True
    assert pick.typed("world", "3") == "3"
    for name, text in (("seed", "abc"), ("seed", "1.5"), ("gui", "yes"), ("use_sim_time", "1")):
        with pytest.raises(ValueError, match=name):
            pick.typed(name, text)


def fake_launch(monkeypatch) -> dict[str, list]:
    """Stand-ins for the launch and launch_ros classes generate_launch_description uses;
    what each was made with is recorded."""
    made: dict[str, list] = {}

    def recorder(kind: str):
        class Made:
            def __init__(self, *args, **kwargs):
                self.args, self.kwargs = args, kwargs
                made.setdefault(kind, []).append(self)
        return Made

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]

    attrs = {"launch": {}, "launch.actions": {"DeclareLaunchArgument": recorder("argument"),
                                              "OpaqueFunction": recorder("opaque")},
             "launch.launch_description": {"LaunchDescription": recorder("description")},
             "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
             "launch_ros": {}, "launch_ros.actions": {"Node": recorder("node")}}
    for name, members in attrs.items():
        module = types.ModuleType(name)
        module.__dict__.update(members)
        monkeypatch.setitem(sys.modules, name, module)
    return made


def test_the_description_declares_the_arguments_and_makes_the_nodes(pick, monkeypatch):
    made = fake_launch(monkeypatch)
    pick.generate_launch_description()
    declared = {a.args[0]: a.kwargs["default_value"] for a in made["argument"]}
    assert declared == {name: arg.default for name, arg in pick.ARGUMENTS.items()}
    [opaque] = made["opaque"]
    context = dict(declared, checkpoint="models/other.tar", seed="4")
    opaque.kwargs["function"](context)
    nodes = {n.kwargs["name"]: n.kwargs for n in made["node"]}
    assert set(nodes) == {spec.name for spec in pick.NODES.values()}
    for spec in pick.NODES.values():
        node = nodes[spec.name]
        assert (node["package"], node["executable"], node["output"]) == (spec.package, spec.executable, "screen")
        params_file, overrides = node["parameters"]
        assert Path(params_file) == SHARE / "config" / spec.params_file and Path(params_file).is_file()
        assert overrides == pick.node_parameters(spec, context)
    assert nodes["graspnet_detector"]["parameters"][1]["checkpoint_path"] == "models/other.tar"
    assert nodes["panda_sim"]["parameters"][1]["seed"] == 4


def test_setup_installed_the_launch_and_config_files_under_the_venv(pick):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    assert (Path(sys.prefix) / "share/ament_index/resource_index/packages/graspnet_ros").is_file()
    assert Path(get_package_share_directory("graspnet_ros")).resolve() == SHARE.resolve()
    launch_file = SHARE / "launch" / "pick.launch.py"
    assert launch_file.is_symlink() and launch_file.resolve() == (REPO_ROOT / "launch" / "pick.launch.py").resolve()
    for spec in pick.NODES.values():
        config = SHARE / "config" / spec.params_file
        assert config.is_symlink() and config.resolve() == (REPO_ROOT / "config" / spec.params_file).resolve()
        # what launch_ros runs for package + executable
        exe = Path(get_package_prefix(spec.package)) / "lib" / spec.package / spec.executable
        assert exe.is_file() and os.access(exe, os.X_OK), exe


def test_share_links_are_idempotent_and_follow_the_checkout(tmp_path):
    layout = load(REPO_ROOT / "scripts" / "install_ament_index.py", "install_ament_index")
    root, prefix = tmp_path / "checkout", tmp_path / "prefix"
    (root / "launch").mkdir(parents=True)
    (root / "config").mkdir()
    (root / "launch" / "pick.launch.py").write_text("# v1\n")
    (root / "launch" / "notes.txt").write_text("not a launch file\n")
    (root / "config" / "a.yaml").write_text("a: 1\n")
    (root / "config" / "b.yaml").write_text("b: 1\n")
    share = prefix / "share" / "graspnet_ros"
    first = layout.link_share(prefix, root)
    assert sorted(p.relative_to(share).as_posix() for p in first) == ["config/a.yaml", "config/b.yaml",
                                                                       "launch/pick.launch.py"]
    assert layout.link_share(prefix, root) == []                       # nothing to do again
    (root / "launch" / "pick.launch.py").write_text("# v2\n")
    assert (share / "launch" / "pick.launch.py").read_text() == "# v2\n"  # a link, not a copy
    (root / "config" / "b.yaml").unlink()
    (share / "config" / "a.yaml").unlink()
    (share / "config" / "a.yaml").write_text("a stale copy\n")
    assert layout.link_share(prefix, root) == [share / "config" / "a.yaml"]
    assert sorted(p.name for p in (share / "config").iterdir()) == ["a.yaml"]
    assert (share / "config" / "a.yaml").is_symlink()


@pytest.mark.ros
@pytest.mark.slow
def test_ros2_launch_brings_the_three_nodes_up_and_down(ros):
    pytest.importorskip("launch_ros", reason=NO_LAUNCH)
    # launch.X modules, not launch: ruff takes `launch` for the launch/ folder (first-party)
    from launch.actions import IncludeLaunchDescription, RegisterEventHandler
    from launch.event_handlers import OnProcessExit, OnProcessStart
    from launch.launch_description import LaunchDescription
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    from launch.launch_service import LaunchService

    from tests.support.param_services import get

    started, exited = [], []
    service = LaunchService()
    service.include_launch_description(LaunchDescription([
        RegisterEventHandler(OnProcessStart(on_start=lambda event, _: started.append(event.pid))),
        RegisterEventHandler(OnProcessExit(
            on_exit=lambda event, _: exited.append((event.action.name, event.returncode)))),
        IncludeLaunchDescription(PythonLaunchDescriptionSource(str(SHARE / "launch" / "pick.launch.py")),
                                 launch_arguments={"seed": "3"}.items()),
    ]))
    start = ros.node.resolve_service_name(names.START)

    def up() -> bool:
        return bool(exited) or (
            {"panda_sim", "graspnet_detector", "grasp_run_executor"} <= set(ros.node.get_node_names())
            and ros.node.count_publishers(names.BEST_GRASP) > 0
            and ros.node.count_publishers(names.JOINT_STATES) > 0
            and start in dict(ros.node.get_service_names_and_types()))

    seen: dict = {}

    def watch() -> None:
        try:
            seen["up"] = wait_until(up, 240.0) and not exited
            if seen["up"]:
                seen["seed"] = get(ros, "panda_sim", "seed")["seed"]
                seen["sim_time"] = get(ros, "graspnet_detector", "use_sim_time")["use_sim_time"]
        except Exception as e:  # noqa: BLE001 - reported below, after the shutdown
            seen["error"] = repr(e)
        finally:
            service.shutdown()

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    service.run()   # in the main thread: launch installs its signal handlers
    watcher.join(timeout=30.0)
    assert seen.get("up"), f"not up: {seen}, exited: {exited}"
    assert (seen["seed"], seen["sim_time"]) == (3, True), seen
    assert len(started) == 3, started

    def alive(pid: int) -> bool:
        try:
            return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
        except OSError:
            return False

    assert wait_until(lambda: not any(alive(pid) for pid in started), 20.0), \
        [pid for pid in started if alive(pid)]
