"""The Panda's URDF as ROS tools read it: pybullet_data's panda.urdf plus the camera and a world root.

`robot_description()` returns the text the simulator publishes on `robot_description` and
from which it derives its TF tree. Compared with panda.urdf (which pybullet and Pinocchio
load directly, see robot.URDF_PATH) it adds:

- a `world` root link and a fixed joint `world` -> `panda_link0` (identity: the robot base
  stands at the world origin). Fixed joints add no degree of freedom, so Pinocchio keeps
  nq = 9 and the same joint order, and every frame's pose in its universe is unchanged.
- `camera_link` (REP 103 body axes: x forward along the optical axis, y left, z up) on a
  fixed joint from `panda_hand`, and `camera_optical_frame` (REP 103 optical axes: z forward,
  x right, y down) on a fixed joint from `camera_link`, rotated by the standard optical
  rotation rpy = (-pi/2, 0, -pi/2). Both frames share one origin, the mount point, as
  camera drivers (e.g. realsense2_camera's colour frames) lay them out. The pose of
  `camera_link` in `panda_hand` is computed from config/robot.yaml's `camera_mount`, so
  that panda_hand -> camera_link -> camera_optical_frame composes to exactly the mount.
- absolute `file://` mesh URIs instead of panda.urdf's `package://meshes/...`, which no
  ROS package on this machine resolves (RViz, Pinocchio and pybullet read `file://` paths).

The added links carry no <inertial>: Pinocchio and robot_state_publisher treat them as
frames, but pybullet gives such links 1 kg, so the simulator keeps loading panda.urdf.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from panda_description.config import RobotConfig, load_robot_config
from panda_description.robot import CAMERA_FRAME, HAND_FRAME, MESH_DIR, URDF_PATH, WORLD_FRAME

CAMERA_LINK = "camera_link"
BASE_LINK = "panda_link0"
# camera_link -> camera_optical_frame: optical z = body x, optical x = -body y, optical y = -body z.
OPTICAL_RPY: tuple[float, float, float] = (-math.pi / 2, 0.0, -math.pi / 2)


def rotation_from_rpy(rpy) -> np.ndarray:
    """URDF rpy (fixed axes: roll about x, then pitch about y, then yaw about z) -> 3x3."""
    return Rotation.from_euler("xyz", rpy).as_matrix()


def origin_matrix(xyz, rpy) -> np.ndarray:
    """4x4 of a URDF <origin xyz rpy>."""
    T = np.eye(4)
    T[:3, :3] = rotation_from_rpy(rpy)
    T[:3, 3] = xyz
    return T


def rpy_from_rotation(R: np.ndarray) -> np.ndarray:
    """Inverse of rotation_from_rpy, pitch in [-pi/2, pi/2]. At pitch = +-pi/2 (the camera_link
    of a mount without rotation: its x is the hand's z) roll and yaw turn about one axis; yaw
    is then set to 0, without scipy's gimbal-lock warning."""
    R = np.asarray(R, dtype=float)
    c = math.hypot(R[2, 1], R[2, 2])
    pitch = math.atan2(-R[2, 0], c)
    if c < 1e-12:
        return np.array([math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0])
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


def camera_link_pose(camera_mount: np.ndarray) -> np.ndarray:
    """4x4 pose of camera_link in panda_hand for a camera_mount (pose of camera_optical_frame
    in panda_hand): the mount's origin, body axes = optical axes rotated back by OPTICAL_RPY."""
    T = np.array(camera_mount, dtype=float)
    T[:3, :3] = T[:3, :3] @ rotation_from_rpy(OPTICAL_RPY).T
    return T


def _fmt(values) -> str:
    # repr() of a float round-trips exactly: the parsed URDF reproduces the computed numbers.
    return " ".join(repr(float(v) + 0.0) for v in values)   # + 0.0: no "-0.0"


def _mesh_uri(filename: str, mesh_dir: Path) -> str:
    """panda.urdf's mesh references resolved against mesh_dir, as absolute file:// URIs."""
    if filename.startswith("file://"):
        return filename
    rel = filename[len("package://"):] if filename.startswith("package://") else filename
    path = Path(rel)
    if not path.is_absolute():
        path = (mesh_dir / path).resolve()
    return path.as_uri()


def _fixed_joint(name: str, parent: str, child: str, T: np.ndarray) -> ET.Element:
    joint = ET.Element("joint", name=name, type="fixed")
    ET.SubElement(joint, "origin", xyz=_fmt(T[:3, 3]), rpy=_fmt(rpy_from_rotation(T[:3, :3])))
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    return joint


def robot_description(config: RobotConfig | None = None, urdf: Path = URDF_PATH,
                      mesh_dir: Path = MESH_DIR) -> str:
    """URDF text of the Panda with `world`, `camera_link` and `camera_optical_frame` (module
    docstring); the camera mount comes from `config` (default: config/robot.yaml)."""
    config = config or load_robot_config()
    root = ET.parse(urdf).getroot()
    for mesh in root.iter("mesh"):
        mesh.set("filename", _mesh_uri(mesh.get("filename", ""), mesh_dir))

    links = {link.get("name") for link in root.findall("link")}
    for name in (WORLD_FRAME, CAMERA_LINK, CAMERA_FRAME):
        if name in links:
            raise ValueError(f"{urdf} already has a link named {name!r}")

    # The root first, the camera after the arm and hand it hangs from.
    root.insert(0, ET.Element("link", name=WORLD_FRAME))
    root.insert(1, _fixed_joint(f"{WORLD_FRAME}_joint", WORLD_FRAME, BASE_LINK, np.eye(4)))
    root.append(ET.Element("link", name=CAMERA_LINK))
    root.append(_fixed_joint(f"{CAMERA_LINK}_joint", HAND_FRAME, CAMERA_LINK,
                             camera_link_pose(config.camera_mount)))
    root.append(ET.Element("link", name=CAMERA_FRAME))
    root.append(_fixed_joint(f"{CAMERA_FRAME}_joint", CAMERA_LINK, CAMERA_FRAME,
                             origin_matrix((0.0, 0.0, 0.0), OPTICAL_RPY)))
    ET.indent(root, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
