"""Pinocchio model of the Panda: forward kinematics of any frame, the camera pose, Jacobians."""

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from panda_description.config import RobotConfig, load_robot_config
from panda_description.robot import FINGER_MAX_M, HAND_FRAME, MESH_DIR, URDF_PATH


class PandaKinematics:
    """FK/Jacobians for a 7-vector (fingers assumed open) or a 9-vector of joint positions.

    Not thread-safe: each instance owns one pinocchio Data. Create one per thread.
    """

    def __init__(self, config: RobotConfig | None = None, urdf: Path = URDF_PATH):
        model, collision_model, _ = pin.buildModelsFromUrdf(
            str(urdf), package_dirs=[str(MESH_DIR)], geometry_types=[pin.COLLISION, pin.VISUAL]
        )
        self._init(model, collision_model, config)

    @classmethod
    def from_urdf_xml(cls, xml: str, config: RobotConfig | None = None,
                      package_dirs: Sequence[str | Path] = (MESH_DIR,)) -> "PandaKinematics":
        """The same model built from URDF text (a robot_description), not from a file.

        Mesh filenames may be absolute (`file:///...` or a plain path) or `package://`
        paths, which are resolved against `package_dirs` (default: the Panda's mesh
        directory, which the package's own URDF uses). Raises ValueError when the text is
        not a URDF Pinocchio can read or the model lacks the Panda's hand frame.
        """
        dirs = [str(d) for d in package_dirs]
        try:
            model = pin.buildModelFromXML(xml)
            collision_model = pin.buildGeomFromUrdfString(model, xml, pin.COLLISION, package_dirs=dirs)
        except (RuntimeError, ValueError) as e:
            raise ValueError(f"cannot build the robot model from the URDF text: {e}") from None
        return cls._from_models(model, collision_model, config)

    @classmethod
    def _from_models(cls, model, collision_model, config: RobotConfig | None) -> "PandaKinematics":
        kin = cls.__new__(cls)
        kin._init(model, collision_model, config)
        return kin

    def _init(self, model, collision_model, config: RobotConfig | None) -> None:
        if not model.existFrame(HAND_FRAME):
            raise ValueError(f"the robot model has no frame '{HAND_FRAME}': not a Panda with its hand")
        self.config = config or load_robot_config()
        self.model, self.collision_model = model, collision_model
        self.data = self.model.createData()
        self.hand_id = self.model.getFrameId(HAND_FRAME)

    def full_q(self, q: np.ndarray, finger_m: float = FINGER_MAX_M) -> np.ndarray:
        """Pads a 7-vector of arm joints with both finger positions [m]."""
        q = np.asarray(q, dtype=float)
        if q.shape == (9,):
            return q
        if q.shape != (7,):
            raise ValueError(f"expected 7 or 9 joint positions, got shape {q.shape}")
        return np.concatenate([q, [finger_m, finger_m]])

    def frame_id(self, frame: str) -> int:
        if not self.model.existFrame(frame):
            raise KeyError(f"the Panda model has no frame '{frame}'")
        return self.model.getFrameId(frame)

    def fk(self, q: np.ndarray, frame: str = HAND_FRAME) -> np.ndarray:
        """4x4 pose of `frame` in world (= panda_link0) at joint positions q."""
        fid = self.frame_id(frame)
        pin.forwardKinematics(self.model, self.data, self.full_q(q))
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous.copy()

    def camera_pose(self, q: np.ndarray) -> np.ndarray:
        """4x4 pose of camera_optical_frame in world at joint positions q."""
        return self.fk(q, HAND_FRAME) @ self.config.camera_mount

    def jacobian(self, q: np.ndarray, frame: str = HAND_FRAME) -> np.ndarray:
        """6x7 frame Jacobian of the arm joints, LOCAL_WORLD_ALIGNED (v in world axes)."""
        fid = self.frame_id(frame)
        q9 = self.full_q(q)
        pin.computeJointJacobians(self.model, self.data, q9)
        pin.updateFramePlacements(self.model, self.data)
        J = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
        return J[:, :7].copy()
