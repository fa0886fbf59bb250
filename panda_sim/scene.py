"""The pybullet scene: floor, table, Panda, objects, stepping, motor commands and ground truth (no ROS)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from panda_description import ALL_JOINTS, ARM_JOINTS, ARM_LIMITS, FINGER_JOINTS, FINGER_MAX_M, URDF_PATH
from panda_sim.world import ObjectSpec, TableSpec, World, mesh_scale, mesh_source, object_vertices

FLOOR_VIEW_HALF_M = 5.0         # the drawn floor's extent from the world origin [m]
FLOOR_VIEW_THICKNESS_M = 0.01
FLOOR_RGBA = (0.85, 0.85, 0.85, 1.0)


@dataclass(frozen=True)
class ContactParams:
    """Contact/solver settings chosen so a force-limited parallel grasp holds.

    Fingers: lateral friction 1.5 (rubber-like pads), spinning friction 0.05 so a cube does
    not pivot about the pad normal while lifted; the URDF's soft pad contact (stiffness 3e4,
    damping 1e3) is kept. Objects use their own friction (world file, default 1.0) and a
    small spinning friction. 100 solver iterations (default 50) let the two opposing finger
    contacts plus gravity converge, so a 20 N grip does not slowly slip.
    """

    solver_iterations: int = 100
    finger_lateral_friction: float = 1.5
    finger_spinning_friction: float = 0.05
    arm_position_gain: float = 0.2    # pybullet POSITION_CONTROL kp (fraction of error per step)
    arm_velocity_gain: float = 1.0    # kd on the velocity error (feed-forward of dq_des)
    finger_position_gain: float = 0.05
    finger_max_velocity_mps: float = 0.2   # URDF limit of the finger joints


@dataclass
class SceneObject:
    spec: ObjectSpec
    body: int
    # mesh origin in the body frame (identity for primitives): SimObject.pose is the mesh origin
    T_body_origin: np.ndarray


def _pose_matrix(pos, quat_xyzw) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(quat_xyzw).as_matrix()
    T[:3, 3] = pos
    return T


class Scene:
    """One pybullet physics client holding the whole scene.

    Time advances only through step(); each step is 1/physics_hz s of sim time.
    """

    def __init__(self, world: World | None = None, gui: bool = False, physics_hz: float = 240.0,
                 contact: ContactParams = ContactParams(), observation_q: np.ndarray | None = None):
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise RuntimeError("pybullet connect failed")
        self.dt = 1.0 / physics_hz
        self.contact = contact
        c = self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(self.dt, physicsClientId=c)
        p.setPhysicsEngineParameter(numSolverIterations=contact.solver_iterations,
                                    deterministicOverlappingPairs=1, physicsClientId=c)
        if gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=c)
        self.floor = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c),
                                       physicsClientId=c)
        # The plane collides but is not drawn (alpha 0 makes TinyRenderer skip it): drawn, it
        # covers every pixel of a view, under the table too. floor_view draws the floor
        # around the table only: the same depth image, 88 instead of 134 ms at 640x480.
        p.changeVisualShape(self.floor, -1, rgbaColor=[1, 1, 1, 0], physicsClientId=c)
        self.floor_view: int | None = None
        self._draw_floor_around(None)
        self.table_body: int | None = None
        self.table: TableSpec | None = None
        self.robot = p.loadURDF(str(URDF_PATH), useFixedBase=True,
                                flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        idx = {p.getJointInfo(self.robot, j, physicsClientId=c)[1].decode(): j
               for j in range(p.getNumJoints(self.robot, physicsClientId=c))}
        links = {p.getJointInfo(self.robot, j, physicsClientId=c)[12].decode(): j
                 for j in range(p.getNumJoints(self.robot, physicsClientId=c))}
        self.joint_index = {n: idx[n] for n in ALL_JOINTS}
        self.link_index = links
        self.arm_idx = [idx[n] for n in ARM_JOINTS]
        self.finger_idx = [idx[n] for n in FINGER_JOINTS]
        self.all_idx = self.arm_idx + self.finger_idx
        for j in self.finger_idx:
            p.changeDynamics(self.robot, j, lateralFriction=contact.finger_lateral_friction,
                             spinningFriction=contact.finger_spinning_friction, physicsClientId=c)
        self.observation_q = (np.asarray(observation_q, float) if observation_q is not None
                              else np.asarray([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]))
        self.objects: dict[str, SceneObject] = {}
        self.steps = 0
        self.reset_robot(self.observation_q)
        if world is not None:
            self.load_world(world)

    # ------------------------------------------------------------------ building
    def set_table(self, table: TableSpec):
        c = self.client
        if self.table_body is not None:
            p.removeBody(self.table_body, physicsClientId=c)
        half = [(table.x_range[1] - table.x_range[0]) / 2, (table.y_range[1] - table.y_range[0]) / 2,
                table.top_z / 2]
        centre = [sum(table.x_range) / 2, sum(table.y_range) / 2, table.top_z / 2]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=table.rgba, physicsClientId=c)
        self.table_body = p.createMultiBody(0, col, vis, centre, physicsClientId=c)
        p.changeDynamics(self.table_body, -1, lateralFriction=table.lateral_friction, physicsClientId=c)
        self.table = table
        self._draw_floor_around(table)

    def _draw_floor_around(self, table: TableSpec | None) -> None:
        """The visible floor: thin visual-only slabs, top face at z = 0, out to
        FLOOR_VIEW_HALF_M, around the table's footprint (nothing collides with them)."""
        c = self.client
        if self.floor_view is not None:
            p.removeBody(self.floor_view, physicsClientId=c)
        r = FLOOR_VIEW_HALF_M
        if table is None:
            slabs = [((-r, r), (-r, r))]
        else:
            (x0, x1), (y0, y1) = table.x_range, table.y_range
            slabs = [((-r, x0), (-r, r)), ((x1, r), (-r, r)), ((x0, x1), (-r, y0)),
                     ((x0, x1), (y1, r))]
        half = [[(xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2, FLOOR_VIEW_THICKNESS_M / 2]
                for xs, ys in slabs]
        centres = [[sum(xs) / 2, sum(ys) / 2, -FLOOR_VIEW_THICKNESS_M / 2] for xs, ys in slabs]
        vis = p.createVisualShapeArray([p.GEOM_BOX] * len(slabs), halfExtents=half,
                                       visualFramePositions=centres,
                                       rgbaColors=[FLOOR_RGBA] * len(slabs), physicsClientId=c)
        self.floor_view = p.createMultiBody(0, -1, vis, [0, 0, 0], physicsClientId=c)

    def load_world(self, world: World):
        self.clear_objects()
        self.set_table(world.table)
        for spec in world.objects:
            self.add_object(spec)

    def add_object(self, spec: ObjectSpec) -> SceneObject:
        if spec.name in self.objects:
            raise ValueError(f"an object named '{spec.name}' already exists")
        c = self.client
        T_body_origin = np.eye(4)
        if spec.shape == "box":
            half = [s / 2 for s in spec.size]
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=spec.rgba, physicsClientId=c)
        elif spec.shape == "cylinder":
            r, h = spec.size[0] / 2, spec.size[2]
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=r, height=h, physicsClientId=c)
            vis = p.createVisualShape(p.GEOM_CYLINDER, radius=r, length=h, rgbaColor=spec.rgba,
                                      physicsClientId=c)
        else:
            src = mesh_source(spec.mesh)
            # The body frame sits at the scaled mesh's bounding-box centre, so the centre of
            # mass is central even for meshes whose origin is off to one side.
            s = mesh_scale(spec)
            off = ((np.asarray(src.origin_xyz) - src.bbox_center) * s).tolist()
            scale = [s * k for k in src.file_scale]
            col = p.createCollisionShape(p.GEOM_MESH, fileName=str(src.obj), meshScale=scale,
                                         collisionFramePosition=off, physicsClientId=c)
            vis = p.createVisualShape(p.GEOM_MESH, fileName=str(src.obj), meshScale=scale,
                                      visualFramePosition=off, rgbaColor=spec.rgba, physicsClientId=c)
            T_body_origin[:3, 3] = -src.bbox_center * s
        quat = Rotation.from_euler("xyz", spec.rpy).as_quat()
        body = p.createMultiBody(spec.mass_kg, col, vis, spec.position, quat, physicsClientId=c)
        p.changeDynamics(body, -1, lateralFriction=spec.lateral_friction,
                         spinningFriction=spec.spinning_friction, rollingFriction=spec.rolling_friction,
                         physicsClientId=c)
        obj = SceneObject(spec, body, T_body_origin)
        self.objects[spec.name] = obj
        return obj

    def remove_object(self, name: str) -> bool:
        obj = self.objects.pop(name, None)
        if obj is None:
            return False
        p.removeBody(obj.body, physicsClientId=self.client)
        return True

    def clear_objects(self):
        for name in list(self.objects):
            self.remove_object(name)

    # ------------------------------------------------------------------ robot
    def reset_robot(self, q_arm: np.ndarray, finger_m: float = FINGER_MAX_M):
        """Teleports the arm (7 rad) and fingers (m each) and holds them there."""
        c = self.client
        for j, q in zip(self.arm_idx, q_arm):
            p.resetJointState(self.robot, j, float(q), 0.0, physicsClientId=c)
        for j in self.finger_idx:
            p.resetJointState(self.robot, j, float(finger_m), 0.0, physicsClientId=c)
        self.command_arm(np.asarray(q_arm, float), np.zeros(7))
        self.command_fingers(finger_m, 20.0)

    def command_arm(self, q_des: np.ndarray, dq_des: np.ndarray):
        """Position control of the 7 arm joints, torques limited to the Panda's tau_max [N m]."""
        p.setJointMotorControlArray(
            self.robot, self.arm_idx, p.POSITION_CONTROL, targetPositions=list(map(float, q_des)),
            targetVelocities=list(map(float, dq_des)), forces=ARM_LIMITS.tau_max.tolist(),
            positionGains=[self.contact.arm_position_gain] * 7,
            velocityGains=[self.contact.arm_velocity_gain] * 7, physicsClientId=self.client)

    def command_fingers(self, target_m, force_n: float):
        """Both fingers (pybullet ignores the URDF mimic) to target_m [m] each (scalar or
        one per finger), pushing with at most force_n [N] each: they stop against an object
        instead of passing through it."""
        targets = np.broadcast_to(np.asarray(target_m, float), (2,))
        for j, tgt in zip(self.finger_idx, targets):
            p.setJointMotorControl2(self.robot, j, p.POSITION_CONTROL, targetPosition=float(tgt),
                                    force=float(force_n), positionGain=self.contact.finger_position_gain,
                                    maxVelocity=self.contact.finger_max_velocity_mps,
                                    physicsClientId=self.client)

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities, applied efforts of ALL_JOINTS (rad or m, /s, N m or N)."""
        st = p.getJointStates(self.robot, self.all_idx, physicsClientId=self.client)
        return (np.array([s[0] for s in st]), np.array([s[1] for s in st]), np.array([s[3] for s in st]))

    def link_pose(self, link: str) -> np.ndarray:
        """4x4 pose of a robot link's URDF frame in world, from pybullet (for checks)."""
        ls = p.getLinkState(self.robot, self.link_index[link], computeForwardKinematics=1,
                            physicsClientId=self.client)
        return _pose_matrix(ls[4], ls[5])

    # ------------------------------------------------------------------ time
    def step(self, n: int = 1):
        for _ in range(n):
            p.stepSimulation(physicsClientId=self.client)
        self.steps += n

    def settle(self, max_steps: int = 2400, lin_tol: float = 0.002, ang_tol: float = 0.02,
               min_steps: int = 60) -> int:
        """Steps until every object moves slower than lin_tol m/s and ang_tol rad/s; returns
        the number of steps taken. Does not count as sim time (see Scene.steps)."""
        for i in range(max_steps):
            p.stepSimulation(physicsClientId=self.client)
            if i >= min_steps and i % 10 == 0 and self._all_still(lin_tol, ang_tol):
                return i + 1
        return max_steps

    def _all_still(self, lin_tol, ang_tol) -> bool:
        for o in self.objects.values():
            v, w = p.getBaseVelocity(o.body, physicsClientId=self.client)
            if np.linalg.norm(v) > lin_tol or np.linalg.norm(w) > ang_tol:
                return False
        return True

    # ------------------------------------------------------------------ ground truth
    def object_pose(self, name: str) -> np.ndarray:
        """4x4 pose of the object's body frame in world."""
        o = self.objects[name]
        return _pose_matrix(*p.getBasePositionAndOrientation(o.body, physicsClientId=self.client))

    def ground_truth(self) -> list[dict]:
        """Per object: name, shape, pose (4x4 of the mesh origin / primitive centre),
        dimensions (m, see SimObject), top_z (m, highest point in world)."""
        out = []
        for name, o in self.objects.items():
            T = self.object_pose(name)
            v = object_vertices(o.spec) @ T[:3, :3].T + T[:3, 3]
            # SimObject: meshes report their world-axis bounding box, primitives their size
            dims = tuple(v.max(0) - v.min(0)) if o.spec.shape == "mesh" else o.spec.size
            out.append(dict(name=name, shape=o.spec.shape, pose=T @ o.T_body_origin,
                            dimensions=dims, top_z=float(v[:, 2].max())))
        return out

    def min_contact_distance(self) -> float:
        """Most negative contact distance among objects, table and floor [m] (0 = touching,
        negative = interpenetration); +inf without contacts."""
        bodies = [o.body for o in self.objects.values()]
        others = bodies + [b for b in (self.table_body, self.floor) if b is not None]
        d = np.inf
        for i, a in enumerate(bodies):
            for b in others[i + 1:]:
                for cp in p.getClosestPoints(a, b, 0.0, physicsClientId=self.client):
                    d = min(d, cp[8])
        return float(d)

    def close(self):
        if self.client is not None and self.client >= 0:
            try:
                p.disconnect(physicsClientId=self.client)
            except p.error:
                pass
            self.client = -1

