"""The pick stack under ROS 2's launch: the simulator, the grasp detector and the executor.

With a full ROS 2 Jazzy install, after scripts/setup.sh (it links this file and config/ into
the venv's share/graspnet_ros) and `source scripts/env.sh`, run
`ros2 launch graspnet_ros pick.launch.py world:=clutter seed:=3` (`--show-args` lists the
arguments). Each node reads its file under config/ and then the parameters its launch
arguments set (NODES), as grasp_harness.pick_stack starts them. ROS 2's launch is not on PyPI:
where it is missing, scripts/demo.sh starts the same three nodes. Nothing of ROS is imported
until generate_launch_description() runs, so the tables below can be read without it.
"""

from dataclasses import dataclass
from pathlib import Path

PACKAGE = "graspnet_ros"   # its share directory holds launch/ and config/


@dataclass(frozen=True)
class Argument:
    default: str
    kind: type            # the type of the parameters it sets: str, int or bool
    description: str


ARGUMENTS = {
    "world": Argument("pick_place", str, "worlds/<name>.yaml, a path to a world file, or clutter"),
    "seed": Argument("0", int, "the sim's seed: clutter layout and depth noise"),
    "checkpoint": Argument("", str, "GraspNet weights (.tar); empty: the detector's own "
                           "(config/graspnet_params.yaml: models/graspnet_panda.tar)"),
    "gui": Argument("false", bool, "pybullet GUI window instead of headless"),
    "use_sim_time": Argument("true", bool, "detector and executor on the sim's /clock"),
}


@dataclass(frozen=True)
class NodeSpec:
    package: str          # `ros2 run <package> <executable>` (scripts/install_ament_index.py)
    executable: str
    name: str             # the node's NODE_NAME
    params_file: str      # under config/
    arguments: dict[str, str]   # launch argument -> parameter

    @property
    def use_sim_time(self) -> bool:
        return "use_sim_time" in self.arguments


NODES = {
    "panda_sim": NodeSpec("panda_sim", "sim", "panda_sim", "sim_params.yaml",
                          {"world": "world", "seed": "seed", "gui": "gui"}),
    "detector": NodeSpec("graspnet_ros", "detector", "graspnet_detector", "graspnet_params.yaml",
                         {"checkpoint": "checkpoint_path", "use_sim_time": "use_sim_time"}),
    "executor": NodeSpec("grasp_run", "executor", "grasp_run_executor", "grasp_run_params.yaml",
                         {"use_sim_time": "use_sim_time"}),
}


def typed(name: str, text: str) -> str | int | bool:
    """A launch argument's text as the type of the parameters it sets."""
    kind = ARGUMENTS[name].kind
    if kind is bool and text.lower() in ("true", "false"):
        return text.lower() == "true"
    if kind is int and text.lstrip("+-").isdigit():
        return int(text)
    if kind is str:
        return text
    expected = "true or false" if kind is bool else "an integer"
    raise ValueError(f"launch argument {name}:={text!r}: must be {expected}")


def node_parameters(spec: NodeSpec, values: dict[str, str]) -> dict[str, str | int | bool]:
    """What the launch arguments' values set on one node, over its parameter file; an empty
    value sets nothing (checkpoint:="" leaves the file's checkpoint_path)."""
    return {param: typed(arg, values[arg]) for arg, param in spec.arguments.items() if values[arg]}


def _nodes(context):
    from ament_index_python.packages import get_package_share_directory
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    config = Path(get_package_share_directory(PACKAGE)) / "config"
    values = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    return [Node(package=spec.package, executable=spec.executable, name=spec.name, output="screen",
                 parameters=[str(config / spec.params_file), node_parameters(spec, values)])
            for spec in NODES.values()]


def generate_launch_description():
    # launch.launch_description, not launch: ruff takes `launch` for this folder (first-party)
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch.launch_description import LaunchDescription

    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=arg.default, description=arg.description)
          for name, arg in ARGUMENTS.items()),
        # The Node actions are made once the arguments' values are known (an empty one sets
        # no parameter).
        OpaqueFunction(function=_nodes),
    ])
