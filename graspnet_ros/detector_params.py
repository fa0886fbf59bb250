"""The detector node's parameters: one frozen dataclass (ros_common.params).

config/graspnet_params.yaml lists every one with its default. Topics are not parameters:
they follow the data flow (ros_common.names), not the scene. Live parameters (top_k,
rate_hz, the crop box, the support plane prior, joint_state_tolerance_s, tf_tolerance_s, the
cloud plausibility checks, fuse_views) are read per cycle and take effect at the next one;
the others build the network, its filters and the cloud's frame source at startup.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, fields

from ros_common.params import param

DEFAULT_CHECKPOINT = "models/graspnet_panda.tar"
# "panda": the open Panda hand against the cloud (what our executor approaches with);
# "graspnet": graspnet-baseline's model-free filter at the predicted width (its demo's)
COLLISION_MODELS = ("panda", "graspnet")
# The backbone's first set-abstraction layer samples 2048 points: fewer cannot feed it.
MIN_NUM_POINT = 2048
_DEVICE = re.compile(r"^(auto|cpu|cuda(:\d+)?)$")
_CROP = "crop box in world (the table workspace)"
# Where a cloud's pose comes from: "tf" looks its frame up in world_frame at the cloud's
# stamp from /tf and /tf_static; "fk" computes it by forward kinematics of the joint state at
# that stamp (the robot model's base standing at world).
FRAME_SOURCES = ("tf", "fk")


@dataclass(frozen=True)
class DetectorParams:
    checkpoint_path: str = param(
        DEFAULT_CHECKPOINT, "GraspNet weights (.tar with model_state_dict); relative paths are "
        "tried from the working directory, then the repository root")
    allow_random_weights: bool = param(False, "run without weights (random init): tests only")
    device: str = param("auto", "torch device: auto (CUDA when present), cpu, cuda or cuda:N")
    seed: int = param(0, "seed of the point sampling and of random weights", low=0)
    torch_threads: int = param(0, "CPU threads for torch; 0 = one per core", low=0)
    num_point: int = param(20000, f"network input points (as in training); at least "
                           f"{MIN_NUM_POINT}, what the backbone samples", low=MIN_NUM_POINT)
    voxel_size: float = param(0.005, "voxel downsampling before sampling; 0 = none", unit="m",
                              low=0.0)
    top_k: int = param(10, "grasps published per frame", low=1, live=True)
    rate_hz: float = param(1.0, "inference rate on the newest cloud (wall clock)", unit="Hz",
                           low=0.0, low_open=True, live=True)
    run_collision: bool = param(True, "collision filter of the decoded grasps on the cropped "
                                "cloud")
    collision_model: str = param("panda", "panda: the open Panda hand (fingers, housing, "
                                 "approach corridor); graspnet: graspnet-baseline's model-free "
                                 "filter", choices=COLLISION_MODELS)
    hand_voxel_size: float = param(0.005, "panda filter: cloud voxel", unit="m", low=0.0)
    hand_max_points: int = param(0, "panda filter: a grasp collides with more cloud points "
                                 "than this inside the open hand", low=0)
    collision_min_depth: float = param(0.005, "panda filter: a grasp whose open hand collides "
                                       "with the table alone at its predicted depth is tried "
                                       "5 mm shallower at a time down to this depth and kept at "
                                       "the first free one; 0 = the predicted depth only",
                                       unit="m", low=0.0)
    collision_voxel_size: float = param(0.01, "graspnet filter: voxel", unit="m", low=0.0,
                                        low_open=True)
    collision_thresh: float = param(0.01, "graspnet filter: threshold (fraction of the region "
                                    "volume)", low=0.0)
    approach_dist: float = param(0.05, "graspnet filter: approach corridor", unit="m", low=0.0)
    crop_x_min: float = param(-0.10, _CROP, unit="m", live=True)
    crop_x_max: float = param(0.80, _CROP, unit="m", live=True)
    crop_y_min: float = param(-0.35, _CROP, unit="m", live=True)
    crop_y_max: float = param(0.35, _CROP, unit="m", live=True)
    crop_z_min: float = param(0.19, _CROP + "; just below the table top (0.20) so the network "
                              "sees the support surface", unit="m", live=True)
    crop_z_max: float = param(0.60, _CROP, unit="m", live=True)
    support_z: float = param(0.20, "support plane (table top) height in world, for the "
                             "objectness prior of min_object_height", unit="m", live=True)
    min_object_height: float = param(0.01, "seeds higher than this above the support plane "
                                     "are object seeds even where the network's objectness "
                                     "misses them; 0 = the network's objectness alone",
                                     unit="m", low=0.0, live=True)
    joint_state_tolerance_s: float = param(0.05, "fk: max |cloud stamp - joint state stamp|",
                                           unit="s", low=0.0, low_open=True, live=True)
    frame_source: str = param("tf", "where the pose of a cloud's frame comes from: tf (/tf and "
                              "/tf_static at the cloud's stamp) or fk (forward kinematics of the "
                              "joint state at its stamp)", choices=FRAME_SOURCES)
    world_frame: str = param("world", "frame of the crop box, the support plane and the published "
                             "grasps")
    base_frame: str = param("panda_link0", "the robot model's root link; fk: its poses are taken "
                            "as poses in world_frame")
    min_range_m: float = param(0.05, "working range of the camera: points nearer than this to "
                               "the optical centre are implausible (dropped; too many refuse "
                               "the cloud)", unit="m", low=0.0, live=True)
    max_range_m: float = param(3.0, "working range of the camera: points farther than this from "
                               "the optical centre are implausible (dropped; too many refuse the "
                               "cloud)", unit="m", low=0.0, low_open=True, live=True)
    max_out_of_range_share: float = param(0.10, "a cloud with more than this share of its finite "
                                          "points outside [min_range_m, max_range_m] is refused "
                                          "(a wrong unit or a broken driver): not run, nothing "
                                          "published", low=0.0, high=1.0, live=True)
    support_plane_tolerance_m: float = param(0.01, "a crop with (almost) no point within this "
                                             "of the support plane z = support_z is warned about "
                                             "(world_frame or support_z wrong?); 0 = no check",
                                             unit="m", low=0.0, live=True)
    fuse_views: int = param(1, "detect on the clouds of the last N camera poses where the "
                            "camera stood still, each placed in world at its own stamp and "
                            "voxel-merged (voxel_size); 1 = each cloud alone. A change "
                            "forgets the views kept so far (the executor's look-around turns "
                            "it on and off)", low=1, live=True)
    tf_tolerance_s: float = param(0.05, "tf: a cloud stamped up to this far past either end of "
                                  "the TF history takes that end's transform", unit="s", low=0.0,
                                  live=True)

    @property
    def crop_lower(self) -> tuple[float, float, float]:
        return (self.crop_x_min, self.crop_y_min, self.crop_z_min)

    @property
    def crop_upper(self) -> tuple[float, float, float]:
        return (self.crop_x_max, self.crop_y_max, self.crop_z_max)

    def validate(self) -> dict[str, str]:
        """Cross-field checks (ros_common.params.from_values calls it)."""
        problems = {}
        if not self.checkpoint_path.strip():
            problems["checkpoint_path"] = "must not be empty"
        if not _DEVICE.match(self.device):
            problems["device"] = f"must be auto, cpu, cuda or cuda:N, got {self.device!r}"
        for axis in "xyz":
            lo, hi = getattr(self, f"crop_{axis}_min"), getattr(self, f"crop_{axis}_max")
            if not lo < hi:
                problems[f"crop_{axis}_max"] = f"must be > crop_{axis}_min ({lo}), got {hi}"
        for name in ("world_frame", "base_frame"):
            frame = getattr(self, name)
            if not frame.strip("/ ") or frame != frame.strip():
                problems[name] = f"must be a frame name (no surrounding blanks), got {frame!r}"
        if not self.min_range_m < self.max_range_m:
            problems["max_range_m"] = (f"must be > min_range_m ({self.min_range_m}), got "
                                       f"{self.max_range_m}")
        if not self.crop_z_min <= self.support_z < self.crop_z_max:
            problems["support_z"] = (f"must lie in the crop box's z range [{self.crop_z_min}, "
                                     f"{self.crop_z_max}), got {self.support_z}")
        return problems


def shared_values(target: type, params: DetectorParams, names: frozenset[str] | None = None) -> dict:
    """The values of the parameters that are also fields of the dataclass `target` (e.g.
    grasp_detector.DetectorConfig), optionally only those in `names`: the detector's
    settings come from the node's parameters by name, in one place."""
    own = {f.name for f in fields(params)}
    return {f.name: getattr(params, f.name) for f in fields(target)
            if f.name in own and (names is None or f.name in names)}
