"""The Franka Panda in one place: URDF, joint names and limits, frames, camera mount, kinematics."""

from panda_description.config import RobotConfig, load_robot_config
from panda_description.kinematics import PandaKinematics
from panda_description.robot import (
    ALL_JOINTS,
    ARM_JOINTS,
    ARM_LIMITS,
    CAMERA_FRAME,
    FINGER_EFFORT_MAX_N,
    FINGER_JOINTS,
    FINGER_MAX_M,
    HAND_FRAME,
    HAND_TO_FINGERTIP_M,
    MESH_DIR,
    TCP_FRAME,
    URDF_PATH,
    WORLD_FRAME,
    JointLimits,
)

__all__ = [
    "ARM_JOINTS", "FINGER_JOINTS", "ALL_JOINTS", "HAND_FRAME", "TCP_FRAME", "CAMERA_FRAME",
    "WORLD_FRAME", "ARM_LIMITS", "FINGER_MAX_M", "FINGER_EFFORT_MAX_N", "HAND_TO_FINGERTIP_M",
    "URDF_PATH", "MESH_DIR", "JointLimits", "RobotConfig", "load_robot_config",
    "PandaKinematics",
]
