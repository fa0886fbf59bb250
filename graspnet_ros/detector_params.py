"""The detector node's parameters: one dataclass, validation, and the rclpy declaration.

Names and defaults are those of seed §4-4 (config/graspnet_params.yaml) plus
`checkpoint_path`, `device`, `seed`, `torch_threads`, `joint_state_tolerance_s`,
`allow_random_weights`, and the support-plane prior `support_z` / `min_object_height`.
Topics are fixed in the node, as in the seed: they follow the data flow, not the scene.

`params_from_values` is plain Python (tested without ROS): it checks every value and raises
one `ParameterError` listing each bad parameter by name. `declare_and_read` declares them on
an rclpy node (dynamic typing, so `-p rate_hz:=1` is accepted as a float) and calls it.
"""

from __future__ import annotations

import math
import re
from dataclasses import MISSING, dataclass, field, fields

DEFAULT_CHECKPOINT = "models/graspnet_panda.tar"
# "panda": the open Panda hand against the cloud (what our executor approaches with);
# "graspnet": graspnet-baseline's model-free filter at the predicted width (its demo's)
COLLISION_MODELS = ("panda", "graspnet")


def _p(default, description: str):
    return field(default=default, metadata={"description": description})


@dataclass(frozen=True)
class DetectorParams:
    checkpoint_path: str = _p(DEFAULT_CHECKPOINT,
                              "GraspNet weights (.tar with model_state_dict); relative paths are "
                              "tried from the working directory, then the repository root")
    allow_random_weights: bool = _p(False, "run without weights (random init): tests only")
    device: str = _p("auto", "torch device: auto, cpu, cuda or cuda:N")
    seed: int = _p(0, "seed of the point sampling and of random weights")
    torch_threads: int = _p(0, "CPU threads for torch; 0 = one per core (as fast as 1 beside "
                            "the simulator on 2 cores, 22 % faster without it)")
    num_point: int = _p(20000, "network input points (as in training)")
    voxel_size: float = _p(0.005, "voxel downsampling before sampling [m]; 0 = none")
    top_k: int = _p(10, "grasps published per frame")
    rate_hz: float = _p(1.0, "inference rate on the newest cloud [Hz, wall clock]")
    run_collision: bool = _p(True, "collision filter of the decoded grasps on the cropped cloud")
    collision_model: str = _p("panda", "panda: the open Panda hand (fingers, housing, approach "
                              "corridor); graspnet: graspnet-baseline's model-free filter")
    hand_voxel_size: float = _p(0.005, "panda filter: cloud voxel [m]")
    hand_max_points: int = _p(0, "panda filter: a grasp collides with more cloud points than "
                              "this inside the open hand")
    collision_voxel_size: float = _p(0.01, "graspnet filter: voxel [m]")
    collision_thresh: float = _p(0.01, "graspnet filter: threshold (fraction of region volume)")
    approach_dist: float = _p(0.05, "graspnet filter: approach corridor [m]")
    crop_x_min: float = _p(-0.10, "crop box in world [m]")
    crop_x_max: float = _p(0.80, "crop box in world [m]")
    crop_y_min: float = _p(-0.35, "crop box in world [m]")
    crop_y_max: float = _p(0.35, "crop box in world [m]")
    crop_z_min: float = _p(0.19, "crop box in world [m]; just below the table top (0.20)")
    crop_z_max: float = _p(0.60, "crop box in world [m]")
    support_z: float = _p(0.20, "support plane (table top) height in world [m], for the "
                          "objectness prior of min_object_height")
    min_object_height: float = _p(0.01, "seeds higher than this above the support plane are "
                                  "object seeds even where the network's objectness misses "
                                  "them [m]; 0 = the network's objectness alone")
    joint_state_tolerance_s: float = _p(0.05, "max |cloud stamp - joint state stamp| [s]")

    @property
    def crop_lower(self) -> tuple[float, float, float]:
        return (self.crop_x_min, self.crop_y_min, self.crop_z_min)

    @property
    def crop_upper(self) -> tuple[float, float, float]:
        return (self.crop_x_max, self.crop_y_max, self.crop_z_max)


class ParameterError(ValueError):
    """One or more parameters are invalid; `problems` maps each name to what is wrong."""

    def __init__(self, problems: dict[str, str]):
        self.problems = dict(problems)
        super().__init__("invalid parameters: " + "; ".join(
            f"{name}: {why}" for name, why in self.problems.items()))


# The backbone's first set-abstraction layer samples 2048 points (DESIGN.md, "The network").
MIN_NUM_POINT = 2048
_DEVICE = re.compile(r"^(auto|cpu|cuda(:\d+)?)$")


def defaults() -> dict[str, object]:
    return {f.name: f.default for f in fields(DetectorParams) if f.default is not MISSING}


def descriptions() -> dict[str, str]:
    return {f.name: f.metadata.get("description", "") for f in fields(DetectorParams)}


def _coerce(name: str, value, kind: type, problems: dict[str, str]):
    if kind is bool:
        if isinstance(value, bool):
            return value
        problems[name] = f"must be true or false, got {value!r}"
    elif kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        problems[name] = f"must be an integer, got {value!r}"
    elif kind is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if math.isfinite(float(value)):
                return float(value)
            problems[name] = f"must be finite, got {value!r}"
        else:
            problems[name] = f"must be a number, got {value!r}"
    elif kind is str:
        if isinstance(value, str):
            return value
        problems[name] = f"must be a string, got {value!r}"
    return None


def params_from_values(values: dict[str, object]) -> DetectorParams:
    """DetectorParams from name -> value (missing names take their defaults).

    Raises ParameterError naming every invalid parameter (unknown names are ignored: rclpy
    adds its own, e.g. use_sim_time).
    """
    merged = {**defaults(), **{k: v for k, v in values.items() if k in defaults()}}
    problems: dict[str, str] = {}
    kinds = {f.name: {"bool": bool, "int": int, "float": float, "str": str}[f.type]
             if isinstance(f.type, str) else f.type for f in fields(DetectorParams)}
    typed = {name: _coerce(name, merged[name], kinds[name], problems) for name in merged}
    if problems:
        raise ParameterError(problems)

    def need(cond: bool, name: str, why: str) -> None:
        if not cond and name not in problems:
            problems[name] = why

    need(bool(typed["checkpoint_path"].strip()), "checkpoint_path", "must not be empty")
    need(bool(_DEVICE.match(typed["device"])), "device",
         f"must be auto, cpu, cuda or cuda:N, got {typed['device']!r}")
    need(typed["seed"] >= 0, "seed", f"must be >= 0, got {typed['seed']}")
    need(typed["torch_threads"] >= 0, "torch_threads",
         f"must be >= 0, got {typed['torch_threads']}")
    need(typed["num_point"] >= MIN_NUM_POINT, "num_point",
         f"must be >= {MIN_NUM_POINT} (the backbone samples {MIN_NUM_POINT} points), "
         f"got {typed['num_point']}")
    need(typed["voxel_size"] >= 0.0, "voxel_size", f"must be >= 0, got {typed['voxel_size']}")
    need(typed["top_k"] >= 1, "top_k", f"must be >= 1, got {typed['top_k']}")
    need(typed["rate_hz"] > 0.0, "rate_hz", f"must be > 0, got {typed['rate_hz']}")
    need(typed["collision_model"] in COLLISION_MODELS, "collision_model",
         f"must be one of {', '.join(COLLISION_MODELS)}, got {typed['collision_model']!r}")
    need(typed["hand_voxel_size"] >= 0.0, "hand_voxel_size",
         f"must be >= 0, got {typed['hand_voxel_size']}")
    need(typed["hand_max_points"] >= 0, "hand_max_points",
         f"must be >= 0, got {typed['hand_max_points']}")
    need(typed["collision_voxel_size"] > 0.0, "collision_voxel_size",
         f"must be > 0, got {typed['collision_voxel_size']}")
    need(typed["collision_thresh"] >= 0.0, "collision_thresh",
         f"must be >= 0, got {typed['collision_thresh']}")
    need(typed["approach_dist"] >= 0.0, "approach_dist",
         f"must be >= 0, got {typed['approach_dist']}")
    need(typed["min_object_height"] >= 0.0, "min_object_height",
         f"must be >= 0, got {typed['min_object_height']}")
    need(typed["crop_z_min"] <= typed["support_z"] < typed["crop_z_max"], "support_z",
         f"must lie in the crop box's z range [{typed['crop_z_min']}, {typed['crop_z_max']}), "
         f"got {typed['support_z']}")
    need(typed["joint_state_tolerance_s"] > 0.0, "joint_state_tolerance_s",
         f"must be > 0, got {typed['joint_state_tolerance_s']}")
    for axis in "xyz":
        lo, hi = typed[f"crop_{axis}_min"], typed[f"crop_{axis}_max"]
        need(lo < hi, f"crop_{axis}_max", f"must be > crop_{axis}_min ({lo}), got {hi}")
    if problems:
        raise ParameterError(problems)
    return DetectorParams(**typed)


def declare_and_read(node) -> DetectorParams:
    """Declares every parameter on an rclpy node and returns them validated.

    Raises ParameterError (the node should log it and exit non-zero).
    """
    from rcl_interfaces.msg import ParameterDescriptor

    desc = descriptions()
    values = {}
    for name, default in defaults().items():
        param = node.declare_parameter(
            name, default, ParameterDescriptor(description=desc[name], dynamic_typing=True))
        values[name] = param.value
    return params_from_values(values)
