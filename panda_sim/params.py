"""The simulator node's parameters: one frozen dataclass (ros_common.params), as in
config/sim_params.yaml.

Live: the output rates of /clock, /joint_states, the camera and /sim/objects, read at every
physics step. Everything else builds the scene, the camera or the loop at startup.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from panda_sim.clutter import ARRANGEMENTS
from panda_sim.world import WORLDS_DIR
from ros_common.params import param

CLUTTER_WORLD = "clutter"       # not a file: objects generated on the pick_place table
_POS = {"low": 0.0, "low_open": True}     # > 0
_NONNEG = {"low": 0.0}                    # >= 0


def _yaml_files(worlds_dir: Path) -> list[tuple[str, object]]:
    """(stem, parsed content) of each readable .yaml file of worlds_dir, sorted by name."""
    files = []
    for path in sorted(Path(worlds_dir).glob("*.yaml")):
        try:
            files.append((path.stem, yaml.safe_load(path.read_text())))
        except (OSError, yaml.YAMLError):
            continue
    return files


def known_worlds(worlds_dir: Path) -> list[str]:
    """The world names `world` may take: the world files of worlds_dir (the .yaml files
    that are not object-family lists) and "clutter"."""
    return [CLUTTER_WORLD] + [stem for stem, raw in _yaml_files(worlds_dir)
                              if isinstance(raw, dict) and "families" not in raw]


def family_lists(worlds_dir: Path) -> list[str]:
    """The names `clutter_families` may take: the object-family files of worlds_dir."""
    return [stem for stem, raw in _yaml_files(worlds_dir)
            if isinstance(raw, dict) and "families" in raw]


@dataclass(frozen=True)
class SimParams:
    gui: bool = param(False, "pybullet GUI window instead of headless DIRECT")
    real_time_factor: float = param(1.0, "sim seconds per wall second; 0 = as fast as possible",
                                    **_NONNEG)
    physics_hz: float = param(240.0, "physics step rate", unit="Hz", low=1.0)
    world: str = param("pick_place", "worlds/<name>.yaml, a path to a world file, or clutter")
    worlds_dir: str = param("", "directory of the world files; empty = the repository's worlds/")
    clutter_arrangement: str = param("packed", "arrangement of a clutter world",
                                     choices=ARRANGEMENTS)
    clutter_num_objects: int = param(5, "objects of a clutter world", low=1)
    clutter_families: str = param("families", "object families of a clutter world: a "
                                  "worlds/<name>.yaml family list (families, eval_families, "
                                  "flat_families)")
    seed: int = param(0, "seed of the clutter layout and the depth noise", low=0)
    # /clock at the joint states' rate lands on the same physics steps as them (and /tf), so
    # each subscriber wakes once for the three: at 100 Hz it cost the idle stack ~0.1 core
    clock_rate_hz: float = param(60.0, "/clock rate (sim time)", unit="Hz", **_POS, live=True)
    joint_state_rate_hz: float = param(60.0, "/joint_states rate (sim time)", unit="Hz", **_POS,
                                       live=True)
    camera_rate_hz: float = param(2.0, "/camera/depth/points rate (sim time); 0 = off",
                                  unit="Hz", **_NONNEG, live=True)
    objects_rate_hz: float = param(10.0, "/sim/objects rate (sim time); 0 = off", unit="Hz",
                                   **_NONNEG, live=True)
    publish_tf: bool = param(True, "publish the robot's TF tree on /tf (at every joint state) and "
                             "/tf_static; off when a robot_state_publisher does it")
    spin_rate_hz: float = param(60.0, "how often callbacks (trajectories, gripper goals, "
                                "services) are served (sim time)", unit="Hz", **_POS)
    camera_width: int = param(640, "depth image width", unit="px", low=1)
    camera_height: int = param(480, "depth image height", unit="px", low=1)
    camera_vfov_deg: float = param(58.0, "vertical field of view; fx = fy = (H/2)/tan(vfov/2)",
                                   unit="deg", **_POS, high=180.0, high_open=True)
    camera_near_m: float = param(0.05, "render near clip plane", **_POS)
    camera_far_m: float = param(3.0, "render far clip plane", **_POS)
    camera_min_range_m: float = param(0.10, "nearest valid depth (z) of the sensor", **_NONNEG)
    camera_max_range_m: float = param(2.0, "farthest valid depth (z) of the sensor", **_POS)
    depth_noise: bool = param(True, "stereo disparity noise model (panda_sim.depth_camera)")
    depth_noise_baseline_m: float = param(0.05, "stereo baseline of the noise model", **_POS)
    depth_noise_sigma_px: float = param(0.08, "disparity noise (standard deviation)", unit="px",
                                        **_NONNEG)
    depth_noise_dropout: float = param(0.0, "fraction of pixels lost", unit="fraction",
                                       low=0.0, high=1.0)
    solver_iterations: int = param(100, "pybullet constraint solver iterations", low=1)
    finger_friction: float = param(1.5, "lateral friction of the finger pads", **_NONNEG)
    arm_position_gain: float = param(0.2, "pybullet position control gain of the arm joints",
                                     **_POS)
    arm_velocity_gain: float = param(1.0, "pybullet velocity control gain of the arm joints",
                                     **_NONNEG)
    default_grip_force_n: float = param(20.0, "force of each finger for a gripper goal whose "
                                        "max_effort is <= 0 (at most the URDF's 20)", unit="N",
                                        **_NONNEG)
    hand_speed_mps: float = param(0.05, "speed of each finger's target during a gripper goal "
                                  "(0.05: the 40 mm stroke in 0.8 s)", unit="m/s", **_POS,
                                  high=0.2)
    hand_goal_tolerance_m: float = param(0.001, "a gripper goal is reached when the gap is this "
                                         "close to its position", unit="m", **_POS)
    hand_stall_timeout_s: float = param(0.4, "a gripper goal stalls when the gap moved less "
                                        "than 0.5 mm over this much sim time", unit="s", **_POS)

    @property
    def worlds_path(self) -> Path:
        return Path(self.worlds_dir) if self.worlds_dir else WORLDS_DIR

    def validate(self) -> dict[str, str]:
        """Cross-field checks (ros_common.params.from_values calls it)."""
        problems = {}
        if self.worlds_dir and not self.worlds_path.is_dir():
            problems["worlds_dir"] = f"no such directory: {self.worlds_dir!r}"
        elif Path(self.world).suffix:
            if not Path(self.world).is_file():
                problems["world"] = f"no world file at {self.world!r}"
        elif self.world not in (known := known_worlds(self.worlds_path)):
            problems["world"] = (f"unknown world {self.world!r}: known worlds are "
                                 f"{', '.join(known)} (the world files of {self.worlds_path}), "
                                 f"or give a path to a world .yaml")
        if (self.world == CLUTTER_WORLD and self.worlds_path.is_dir()
                and self.clutter_families not in (lists := family_lists(self.worlds_path))):
            problems["clutter_families"] = (f"unknown family list {self.clutter_families!r}: "
                                            f"{self.worlds_path} has {', '.join(lists)}")
        if self.camera_far_m <= self.camera_near_m:
            problems["camera_far_m"] = f"must be > camera_near_m ({self.camera_near_m}), got " \
                                       f"{self.camera_far_m}"
        if self.camera_max_range_m <= self.camera_min_range_m:
            problems["camera_max_range_m"] = (f"must be > camera_min_range_m "
                                              f"({self.camera_min_range_m}), got "
                                              f"{self.camera_max_range_m}")
        return problems
