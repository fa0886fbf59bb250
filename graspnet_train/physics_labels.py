"""Grasps tried in physics: a floating Panda hand in pybullet picks one object off the training table."""

from __future__ import annotations

import math
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation, Slerp

from panda_description import FINGER_MAX_M, MESH_DIR, URDF_PATH
from panda_sim.world import ObjectSpec, TableSpec, World, mesh_scale, mesh_source

OUTCOMES = ("success", "contact on approach", "closed on nothing", "slipped on lift", "dropped on shake")

# panda_hand origin to the fingertips along its z [m]: finger joints at 0.0584, finger
# meshes 0.0538 long (graspnet_ros/gripper.py); the grasp frame puts the tips at x = depth.
HAND_TO_TIP_M = 0.0584 + 0.0538
PAD_MIDDLE_M = 0.013  # fingertip to the middle of the 0.026 m pad
HAND_LINKS = ("panda_hand", "panda_leftfinger", "panda_rightfinger")


@dataclass(frozen=True)
class TrialConfig:
    """One grasp trial. Lengths in m, speeds in m/s, forces in N, times in s, angles in rad.

    The hand is carried by a pybullet fixed constraint whose target moves along the path
    (rather than teleported), so contacts push back on it and a held object is accelerated
    by the fingers' friction alone, as with an arm holding the hand.
    """

    physics_hz: float = 240.0
    solver_iterations: int = 100        # as panda_sim.scene.ContactParams
    settle_s: float = 0.2               # the object rests on the table before the hand moves
    pregrasp_backoff_m: float = 0.05    # = GripperModel.approach_dist, the corridor labels keep free
    approach_speed_mps: float = 0.10
    arrive_tol_m: float = 0.002         # the hand has arrived when this close to the grasp pose
    approach_timeout_s: float = 0.5     # beyond the nominal travel time
    touch_dist_m: float = 0.0           # approach: contacts at or below this distance are a touch
    hold_dist_m: float = 0.001          # holding: a finger this close to the object touches it
    # The URDF's pad contact (stiffness 3e4 N/m) lets a 70 N squeeze sink a finger edge ~1 cm
    # into a box corner; the Panda's fingers are hard plastic.
    finger_contact_stiffness: float = 1e6   # N/m
    finger_contact_damping: float = 1e3     # N s/m
    close_force_n: float = 70.0         # squeeze on the object: Franka Hand continuous force
    close_speed_mps: float = 0.05       # per finger (Franka Hand datasheet)
    close_hold_s: float = 0.3           # squeezing after the fingers stop
    empty_gap_m: float = 0.002          # a pad-to-pad gap below this holds nothing
    lift_m: float = 0.10
    lift_speed_mps: float = 0.10
    shake_shift_m: float = 0.02         # sideways shakes along world x and y
    shake_angle_rad: float = math.radians(20.0)  # turns about the approach and closing axes
    shake_step_s: float = 0.25          # each shake half-cycle
    hold_force_n: float = 500.0         # what the constraint may apply to carry the hand
    table: TableSpec = field(default_factory=TableSpec)


@dataclass
class GraspTrial:
    """Result of one try_grasp: outcome is one of OUTCOMES; lengths in m."""

    outcome: str
    success: bool
    gap_m: float            # pad-to-pad gap after closing (nan when not closed)
    object_lift_m: float    # how far the object's centre rose by the end (or the abort)
    contact_with: str = ""  # on an aborted approach: "object", "table" or both
    steps: int = 0


# ----------------------------------------------------------------------------- hand URDF

@lru_cache(maxsize=1)
def hand_urdf() -> str:
    """Path of a URDF (a temp file, one per process) holding only panda.urdf's hand and two
    fingers (joints, collision meshes, contact parameters and masses as there), with
    panda_hand as the floating base and its inertial frame moved to the link origin, so the
    base pose pybullet reports is the link frame."""
    root = ET.parse(URDF_PATH).getroot()
    out = ET.Element("robot", name="panda_hand_only")
    for link in root.findall("link"):
        if link.get("name") in HAND_LINKS:
            out.append(link)
    for joint in root.findall("joint"):
        if joint.get("name") in ("panda_finger_joint1", "panda_finger_joint2"):
            mimic = joint.find("mimic")
            if mimic is not None:
                joint.remove(mimic)     # pybullet ignores it; see _Trial.set_fingers
            out.append(joint)
    for link in out.findall("link"):
        for visual in link.findall("visual"):
            link.remove(visual)         # DIRECT trials render nothing
    hand = next(lk for lk in out.findall("link") if lk.get("name") == "panda_hand")
    hand.find("inertial/origin").set("xyz", "0 0 0")
    for mesh in out.iter("mesh"):
        mesh.set("filename", str(MESH_DIR / mesh.get("filename").replace("package://", "")))
    with tempfile.NamedTemporaryFile("wb", prefix="panda_hand_only_", suffix=".urdf", delete=False) as f:
        ET.ElementTree(out).write(f)
    return f.name


# ----------------------------------------------------------------------------- poses

def hand_pose_from_grasp(T_world_grasp: np.ndarray, depth_m: float) -> tuple[np.ndarray, np.ndarray]:
    """panda_hand position (3,) and quaternion xyzw of a grasp frame (x approach, y closing,
    z thickness, origin the grasp point) at `depth_m`: hand z = approach, hand y = closing."""
    R = np.asarray(T_world_grasp, dtype=np.float64)[:3, :3]
    ax, ay, az = R[:, 0], R[:, 1], R[:, 2]
    R_hand = np.stack([-az, ay, ax], axis=1)
    pos = np.asarray(T_world_grasp, dtype=np.float64)[:3, 3] + ax * (depth_m - HAND_TO_TIP_M)
    return pos, Rotation.from_matrix(R_hand).as_quat()


# ----------------------------------------------------------------------------- the world

def _object_body(client: int, spec: ObjectSpec) -> int:
    """The object as panda_sim.scene.Scene.add_object builds it (same shapes, mass, friction)."""
    if spec.shape == "box":
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[s / 2 for s in spec.size], physicsClientId=client)
    elif spec.shape == "cylinder":
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=spec.size[0] / 2, height=spec.size[2],
                                     physicsClientId=client)
    else:
        src = mesh_source(spec.mesh)
        s = mesh_scale(spec)
        offset = ((np.asarray(src.origin_xyz) - src.bbox_center) * s).tolist()
        col = p.createCollisionShape(p.GEOM_MESH, fileName=str(src.obj), meshScale=[s * k for k in src.file_scale],
                                     collisionFramePosition=offset, physicsClientId=client)
    quat = Rotation.from_euler("xyz", spec.rpy).as_quat()
    body = p.createMultiBody(spec.mass_kg, col, -1, spec.position, quat, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=spec.lateral_friction, spinningFriction=spec.spinning_friction,
                     rollingFriction=spec.rolling_friction, physicsClientId=client)
    return body


def _table_body(client: int, table: TableSpec) -> int:
    half = [(table.x_range[1] - table.x_range[0]) / 2, (table.y_range[1] - table.y_range[0]) / 2, table.top_z / 2]
    centre = [sum(table.x_range) / 2, sum(table.y_range) / 2, table.top_z / 2]
    body = p.createMultiBody(0, p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client),
                             -1, centre, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=table.lateral_friction, physicsClientId=client)
    return body


def _connect(cfg: TrialConfig) -> int:
    c = p.connect(p.DIRECT)
    p.resetSimulation(physicsClientId=c)
    p.setGravity(0, 0, -9.81, physicsClientId=c)
    p.setTimeStep(1.0 / cfg.physics_hz, physicsClientId=c)
    p.setPhysicsEngineParameter(numSolverIterations=cfg.solver_iterations, deterministicOverlappingPairs=1,
                                physicsClientId=c)
    return c


def _single_object(world_or_object) -> ObjectSpec:
    if isinstance(world_or_object, World):
        if len(world_or_object.objects) != 1:
            raise ValueError(f"try_grasp needs a world with one object, got {len(world_or_object.objects)}")
        return world_or_object.objects[0]
    return world_or_object


def settle_object(spec: ObjectSpec, cfg: TrialConfig = TrialConfig(), max_s: float = 3.0) -> ObjectSpec:
    """The spec at the pose where it comes to rest on the table (released from spec's pose)."""
    c = _connect(cfg)
    try:
        _table_body(c, cfg.table)
        body = _object_body(c, spec)
        for k in range(int(max_s * cfg.physics_hz)):
            p.stepSimulation(physicsClientId=c)
            if k > 30:
                v, w = p.getBaseVelocity(body, physicsClientId=c)
                if np.linalg.norm(v) < 1e-3 and np.linalg.norm(w) < 1e-2:
                    break
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=c)
    finally:
        p.disconnect(c)
    return replace(spec, position=tuple(pos), rpy=tuple(Rotation.from_quat(quat).as_euler("xyz")))


# ----------------------------------------------------------------------------- a trial

class _Trial:
    """One fresh pybullet client with the table, the object and the floating hand."""

    def __init__(self, spec: ObjectSpec, hand_pos: np.ndarray, hand_quat: np.ndarray, opening_m: float,
                 cfg: TrialConfig):
        self.cfg = cfg
        self.c = c = _connect(cfg)
        self.table = _table_body(c, cfg.table)
        self.obj = _object_body(c, spec)
        self.hand = p.loadURDF(hand_urdf(), hand_pos.tolist(), hand_quat.tolist(), physicsClientId=c)
        self.fingers = [j for j in range(p.getNumJoints(self.hand, physicsClientId=c))
                        if p.getJointInfo(self.hand, j, physicsClientId=c)[2] == p.JOINT_PRISMATIC]
        for j in self.fingers:
            p.resetJointState(self.hand, j, opening_m / 2, physicsClientId=c)
            p.changeDynamics(self.hand, j, contactStiffness=cfg.finger_contact_stiffness,
                             contactDamping=cfg.finger_contact_damping, physicsClientId=c)
        self.hold = p.createConstraint(self.hand, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                       hand_pos.tolist(), childFrameOrientation=hand_quat.tolist(),
                                       physicsClientId=c)
        self.steps = 0
        self.set_fingers(opening_m / 2)
        self.pos, self.quat = np.asarray(hand_pos, float), np.asarray(hand_quat, float)
        self.obj_z0 = self.object_pos()[2]

    def close(self):
        p.disconnect(self.c)

    def set_fingers(self, target_m: float):
        """Each finger towards target_m [m], squeezing with at most cfg.close_force_n.

        Both fingers get the same command, so they close symmetrically until they touch, as
        the Panda's coupled fingers do. A JOINT_GEAR coupling does not keep them symmetric
        when one finger is pushed; with two saturated motors the pair may drift sideways,
        by about 1-2 mm/s at 100 solver iterations, which a trial's second of squeeze allows.
        """
        for j in self.fingers:
            p.setJointMotorControl2(self.hand, j, p.POSITION_CONTROL, targetPosition=target_m,
                                    force=self.cfg.close_force_n, maxVelocity=self.cfg.close_speed_mps,
                                    physicsClientId=self.c)

    def step(self, n: int = 1):
        for _ in range(n):
            p.stepSimulation(physicsClientId=self.c)
            self.steps += 1

    def hand_pose(self) -> tuple[np.ndarray, np.ndarray]:
        pos, quat = p.getBasePositionAndOrientation(self.hand, physicsClientId=self.c)
        return np.asarray(pos), np.asarray(quat)

    def object_pos(self) -> np.ndarray:
        return np.asarray(p.getBasePositionAndOrientation(self.obj, physicsClientId=self.c)[0])

    def gap_m(self) -> float:
        return float(sum(p.getJointState(self.hand, j, physicsClientId=self.c)[0] for j in self.fingers))

    def touching(self, a: int, b: int, link_a: int | None = None, dist_m: float | None = None) -> bool:
        kw = {} if link_a is None else dict(linkIndexA=link_a)
        pts = p.getContactPoints(a, b, physicsClientId=self.c, **kw)
        limit = self.cfg.touch_dist_m if dist_m is None else dist_m
        return any(pt[8] <= limit for pt in pts)

    def pinched(self) -> bool:
        """Both fingers touch the object."""
        return all(self.touching(self.hand, self.obj, j, self.cfg.hold_dist_m) for j in self.fingers)

    def held(self) -> bool:
        """Both fingers touch the object and the table does not carry it."""
        return self.pinched() and not self.touching(self.obj, self.table) and self.gap_m() > self.cfg.empty_gap_m

    def move_to(self, pos: np.ndarray, quat: np.ndarray, duration_s: float, abort_on_contact: bool = False,
                extra_s: float = 0.0) -> str:
        """Moves the hold target from the current target to (pos, quat) over duration_s, then
        waits up to extra_s for the hand to arrive. Returns "" or what it touched."""
        n = max(1, int(round(duration_s * self.cfg.physics_hz)))
        m = n + int(extra_s * self.cfg.physics_hz)
        s = np.minimum(1.0, np.arange(1, m + 1) / n)
        quats = Slerp([0.0, 1.0], Rotation.from_quat([self.quat, quat]))(s).as_quat()
        targets = self.pos + s[:, None] * (np.asarray(pos) - self.pos)
        for k in range(m):
            p.changeConstraint(self.hold, targets[k].tolist(), jointChildFrameOrientation=quats[k].tolist(),
                               maxForce=self.cfg.hold_force_n, physicsClientId=self.c)
            self.step()
            if abort_on_contact:
                hit = [name for name, body in (("object", self.obj), ("table", self.table))
                       if self.touching(self.hand, body)]
                if hit:
                    return " and ".join(hit)
                if s[k] >= 1.0 and np.linalg.norm(self.hand_pose()[0] - pos) < self.cfg.arrive_tol_m:
                    break
        self.pos, self.quat = np.asarray(pos, float), np.asarray(quat, float)
        return ""


def try_grasp(world_or_object: World | ObjectSpec, grasp_pose_world: np.ndarray, depth_m: float = 0.02,
              width_m: float | None = None, cfg: TrialConfig = TrialConfig()) -> GraspTrial:
    """Tries one grasp in a fresh pybullet client (deterministic for the same arguments).

    grasp_pose_world: 4x4 grasp frame (x approach, y closing, origin the grasp point) with the
    fingertips `depth_m` beyond the grasp point along the approach (graspnet_ros/gripper.py).
    width_m: the opening the hand approaches with; None = fully open (0.08), as the labels
    assume. The object's spec pose should be a resting pose (settle_object).
    The hand starts pregrasp_backoff_m back along the approach, comes straight in (aborting
    on any contact with the object or table), closes with close_force_n, lifts lift_m and
    shakes; success = the object is still held (both fingers touch it, off the table).
    """
    spec = _single_object(world_or_object)
    T = np.asarray(grasp_pose_world, dtype=np.float64)
    opening = 2 * FINGER_MAX_M if width_m is None else float(np.clip(width_m, 0.0, 2 * FINGER_MAX_M))
    pos, quat = hand_pose_from_grasp(T, depth_m)
    approach = T[:3, 0] / np.linalg.norm(T[:3, 0])
    start = pos - approach * cfg.pregrasp_backoff_m
    tr = _Trial(spec, start, quat, opening, cfg)
    try:
        def result(outcome: str, gap: float = float("nan"), touched: str = "") -> GraspTrial:
            lift = float(tr.object_pos()[2] - tr.obj_z0)
            return GraspTrial(outcome, outcome == "success", gap, lift, touched, tr.steps)

        tr.move_to(start, quat, cfg.settle_s, abort_on_contact=True)   # hold still while the object rests
        hit = tr.move_to(pos, quat, cfg.pregrasp_backoff_m / cfg.approach_speed_mps, abort_on_contact=True,
                         extra_s=cfg.approach_timeout_s)
        if hit:
            return result("contact on approach", touched=hit)
        tr.set_fingers(0.0)
        close_s = opening / 2 / cfg.close_speed_mps
        tr.step(int((close_s + cfg.close_hold_s) * cfg.physics_hz))
        gap = tr.gap_m()
        if gap <= cfg.empty_gap_m or not tr.pinched():
            return result("closed on nothing", gap)
        lifted = tr.pos + np.array([0.0, 0.0, cfg.lift_m])
        tr.move_to(lifted, quat, cfg.lift_m / cfg.lift_speed_mps, extra_s=0.2)
        if not tr.held():
            return result("slipped on lift", gap)
        for target_pos, target_quat in _shakes(tr.pos, quat, T[:3, :3], cfg):
            tr.move_to(target_pos, target_quat, cfg.shake_step_s)
        tr.step(int(0.2 * cfg.physics_hz))
        if not tr.held():
            return result("dropped on shake", gap)
        return result("success", gap)
    finally:
        tr.close()


def _shakes(pos: np.ndarray, quat: np.ndarray, R_grasp: np.ndarray, cfg: TrialConfig):
    """(position, quaternion) targets: sideways along world x and y, then turns about the
    approach and the closing axis, each out and back through the start pose."""
    rot = Rotation.from_quat(quat)
    # turns about the middle of the pads, where the object is, so it is not swung around
    pivot = pos + R_grasp[:, 0] * (HAND_TO_TIP_M - PAD_MIDDLE_M)
    out = []
    for d in (np.array([1.0, 0, 0]), np.array([0, 1.0, 0])):
        for s in (1, -1, 0):
            out.append((pos + s * cfg.shake_shift_m * d, quat))
    for axis in (R_grasp[:, 0], R_grasp[:, 1]):
        for s in (1, -1, 0):
            turn = Rotation.from_rotvec(s * cfg.shake_angle_rad * axis)
            out.append((pivot + turn.apply(pos - pivot), (turn * rot).as_quat()))
    return out
