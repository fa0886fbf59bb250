"""The robot's TF tree from its URDF and joint positions, as robot_state_publisher computes it.

Message-free, so it is testable without ROS: the sim node only copies the numbers into
tf2_msgs/TFMessage. Every joint of the URDF is one link of the tree, parent link -> child
link, the child's pose in the parent:

- fixed joints give the static transforms (/tf_static), once: the joint's <origin>;
- revolute, continuous and prismatic joints give the dynamic ones (/tf), at every joint
  state: <origin> followed by the joint's motion about/along its <axis>.

A moving joint missing from a joint state takes its <mimic> value when it mimics one that
is present (multiplier * q + offset); otherwise the update is refused. The per-update cost
is a few microseconds per joint: plain-float quaternion products, no matrices.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]   # x, y, z, w (geometry_msgs/Quaternion's order)

MOVING_TYPES = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class LinkTransform:
    """Pose of `child` in `parent`: translation [m] and unit quaternion (x, y, z, w)."""

    parent: str
    child: str
    translation: Vec3
    rotation: Quat

    def matrix(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = Rotation.from_quat(self.rotation).as_matrix()
        T[:3, 3] = self.translation
        return T


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str
    parent: str
    child: str
    xyz: Vec3
    quat: Quat                     # of the <origin> rpy
    axis: Vec3                     # unit; (1, 0, 0) when the URDF gives none
    mimic: tuple[str, float, float] | None = None   # (joint, multiplier, offset)


def _floats(text: str | None, default: Sequence[float]) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split()) if text else tuple(default)


def parse_urdf(urdf_text: str) -> tuple[list[str], list[UrdfJoint]]:
    """(link names, joints) of a URDF, in document order."""
    root = ET.fromstring(urdf_text)
    links = [link.get("name") for link in root.findall("link")]
    joints = []
    for j in root.findall("joint"):
        origin = j.find("origin")
        xyz = _floats(origin.get("xyz") if origin is not None else None, (0.0, 0.0, 0.0))
        rpy = _floats(origin.get("rpy") if origin is not None else None, (0.0, 0.0, 0.0))
        axis_el = j.find("axis")
        axis = np.array(_floats(axis_el.get("xyz") if axis_el is not None else None, (1.0, 0.0, 0.0)))
        norm = float(np.linalg.norm(axis))
        axis = axis / norm if norm > 0 else np.array([1.0, 0.0, 0.0])
        m = j.find("mimic")
        mimic = (m.get("joint"), float(m.get("multiplier", 1.0)), float(m.get("offset", 0.0))) \
            if m is not None else None
        quat = Rotation.from_euler("xyz", rpy).as_quat()
        joints.append(UrdfJoint(j.get("name"), j.get("type"), j.find("parent").get("link"),
                                j.find("child").get("link"), tuple(xyz), tuple(quat.tolist()),
                                tuple(axis.tolist()), mimic))
    return links, joints


def _qmul(a: Quat, b: Quat) -> Quat:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def _qrotate(q: Quat, v: Sequence[float]) -> Vec3:
    # v' = v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    x, y, z, w = q
    tx, ty, tz = 2.0 * (y * v[2] - z * v[1]), 2.0 * (z * v[0] - x * v[2]), 2.0 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz, v[2] + w * tz + x * ty - y * tx)


class RobotTf:
    """The TF links of one URDF: `static()` once, `moving(names, positions)` per joint state."""

    def __init__(self, urdf_text: str):
        self.links, joints = parse_urdf(urdf_text)
        bad = [f"{j.name} ({j.type})" for j in joints if j.type not in MOVING_TYPES + ("fixed",)]
        if bad:
            raise ValueError(f"joints of unsupported type (a TF tree from joint states needs fixed, "
                             f"revolute, continuous or prismatic): {', '.join(bad)}")
        children = {j.child for j in joints}
        roots = [link for link in self.links if link not in children]
        if len(roots) != 1:
            raise ValueError(f"a URDF tree has one root link, this one has {roots}")
        self.root = roots[0]
        self.joints = {j.name: j for j in joints}
        self.fixed = [j for j in joints if j.type == "fixed"]
        self.moving_joints = [j for j in joints if j.type in MOVING_TYPES]
        self.moving_joint_names = tuple(j.name for j in self.moving_joints)
        # Prismatic: the axis in the parent's axes, computed once.
        self._slide = {j.name: _qrotate(j.quat, j.axis) for j in self.moving_joints if j.type == "prismatic"}

    def static(self) -> list[LinkTransform]:
        """Every fixed joint's parent -> child transform."""
        return [LinkTransform(j.parent, j.child, j.xyz, j.quat) for j in self.fixed]

    def moving(self, names: Sequence[str], positions: Sequence[float]) -> list[LinkTransform]:
        """Every moving joint's parent -> child transform at these joint positions (rad, m).

        KeyError names the moving joints the joint state lacks (and no mimic supplies)."""
        q = dict(zip(names, positions))
        out = []
        missing = []
        for j in self.moving_joints:
            v = q.get(j.name)
            if v is None:
                if j.mimic is not None and j.mimic[0] in q:
                    v = j.mimic[1] * q[j.mimic[0]] + j.mimic[2]
                else:
                    missing.append(j.name)
                    continue
            v = float(v)
            if j.type == "prismatic":
                s = self._slide[j.name]
                t = (j.xyz[0] + v * s[0], j.xyz[1] + v * s[1], j.xyz[2] + v * s[2])
                out.append(LinkTransform(j.parent, j.child, t, j.quat))
            else:
                h = 0.5 * v
                sh = math.sin(h)
                a = j.axis
                out.append(LinkTransform(j.parent, j.child, j.xyz,
                                         _qmul(j.quat, (a[0] * sh, a[1] * sh, a[2] * sh, math.cos(h)))))
        if missing:
            raise KeyError(f"the joint state lacks the moving joints {missing}")
        return out
