"""The Franka Panda in one place: URDF, joint names and limits, frames, camera mount, kinematics."""

from panda_description.robot import (
    ARM_JOINTS,
    FINGER_JOINTS,
    ALL_JOINTS,
    HAND_FRAME,
    TCP_FRAME,
    CAMERA_FRAME,
    WORLD_FRAME,
    ARM_LIMITS,
    FINGER_MAX_M,
    FINGER_EFFORT_MAX_N,
    HAND_TO_FINGERTIP_M,
    URDF_PATH,
    MESH_DIR,
    JointLimits,
)
from panda_description.config import RobotConfig, load_robot_config
from panda_description.kinematics import PandaKinematics

__all__ = [
    "ARM_JOINTS", "FINGER_JOINTS", "ALL_JOINTS", "HAND_FRAME", "TCP_FRAME", "CAMERA_FRAME",
    "WORLD_FRAME", "ARM_LIMITS", "FINGER_MAX_M", "FINGER_EFFORT_MAX_N", "HAND_TO_FINGERTIP_M",
    "URDF_PATH", "MESH_DIR", "JointLimits", "RobotConfig", "load_robot_config",
    "PandaKinematics",
]
