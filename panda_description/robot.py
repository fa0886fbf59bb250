"""Names, frames and limits of the Franka Panda (pybullet_data's franka_panda/panda.urdf)."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet_data

# One URDF for pybullet and Pinocchio, so simulation and planning share the same geometry.
MESH_DIR = Path(pybullet_data.getDataPath()) / "franka_panda"
URDF_PATH = MESH_DIR / "panda.urdf"

ARM_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS: tuple[str, ...] = ("panda_finger_joint1", "panda_finger_joint2")
ALL_JOINTS: tuple[str, ...] = ARM_JOINTS + FINGER_JOINTS

WORLD_FRAME = "world"              # = panda_link0, the robot base on the floor
HAND_FRAME = "panda_hand"          # z = approach, y = finger closing axis
TCP_FRAME = "panda_grasptarget"    # 0.105 m along the hand's z: between the fingertips
CAMERA_FRAME = "camera_optical_frame"

# Hand origin to the middle of the finger pads along the hand's z [m]: the finger joint
# sits at 0.0584 m and the pads end near 0.11 m; 0.105 is the URDF's grasptarget.
HAND_TO_FINGERTIP_M = 0.105

FINGER_MAX_M = 0.04          # each finger travels 0..0.04 m: the hand opens 0.08 m
FINGER_EFFORT_MAX_N = 20.0   # URDF effort limit of each finger joint


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits of the 7 arm joints (rad, rad/s, rad/s², rad/s³, N·m)."""

    q_min: np.ndarray
    q_max: np.ndarray
    dq_max: np.ndarray
    ddq_max: np.ndarray
    dddq_max: np.ndarray
    tau_max: np.ndarray

    def clip(self, q: np.ndarray) -> np.ndarray:
        return np.clip(q, self.q_min, self.q_max)

    def within(self, q: np.ndarray, tol: float = 0.0) -> bool:
        return bool(np.all(q >= self.q_min - tol) and np.all(q <= self.q_max + tol))


# Franka Emika Panda datasheet ("Robot and interface specifications"). The URDF's position
# limits are slightly wider; the datasheet's are what the real controller enforces.
ARM_LIMITS = JointLimits(
    q_min=np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]),
    q_max=np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]),
    dq_max=np.array([2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100]),
    ddq_max=np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]),
    dddq_max=np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]),
    tau_max=np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]),
)
