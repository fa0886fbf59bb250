"""Reads config/robot.yaml: the camera mount on the hand, the observation and look-around poses."""

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

REPO_ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = Path(os.environ.get("GRASPNET_ROS_CONFIG", REPO_ROOT / "config"))


@dataclass(frozen=True)
class RobotConfig:
    """camera_mount: 4x4 pose of camera_optical_frame in panda_hand; observation_q: 7 rad;
    look_around_q: (N, 7) rad, other views to try when nothing is found (may be empty)."""

    camera_mount: np.ndarray
    observation_q: np.ndarray
    look_around_q: np.ndarray


def pose_from_xyz_rpy(xyz, rpy) -> np.ndarray:
    """4x4 homogeneous transform from a translation [m] and fixed-axis roll-pitch-yaw [rad]."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


def load_robot_config(path: str | Path | None = None) -> RobotConfig:
    path = Path(path) if path else CONFIG_DIR / "robot.yaml"
    with open(path) as f:
        raw = yaml.safe_load(f)
    mount = raw["camera_mount"]
    q_obs = np.asarray(raw["observation_q"], dtype=float)
    if q_obs.shape != (7,):
        raise ValueError(f"{path}: observation_q must list 7 joint angles, got {q_obs.shape}")
    looks = np.asarray(raw.get("look_around_q") or np.zeros((0, 7)), dtype=float)
    if looks.ndim != 2 or looks.shape[1] != 7:
        raise ValueError(f"{path}: look_around_q must be a list of 7-angle lists, got shape "
                         f"{looks.shape}")
    return RobotConfig(pose_from_xyz_rpy(mount["xyz"], mount["rpy"]), q_obs, looks)
