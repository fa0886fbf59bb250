"""Planning world on the snapshot: robot meshes (Pinocchio/coal) vs cloud octrees and the table."""

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import cKDTree

from grasp_run.grasp_pose import GraspGeometry
from grasp_run.params import ExecutorParams
from grasp_run.segmentation import grid_labels
from panda_description import FINGER_MAX_M, PandaKinematics
from ros_common.voxels import voxel_first_indices

HAND_GROUP = ("panda_hand", "panda_leftfinger", "panda_rightfinger")
# Links that only turn about the base's vertical axis: the table plane never concerns them.
BASE_LINKS = ("panda_link0", "panda_link1")
TABLE_HALF_EXTENT_M = 2.0
TABLE_THICKNESS_M = 0.4
SELF_FILTER_MARGIN_M = 0.01     # cloud points this close to the robot's own links are the robot
CLUSTER_VOXEL_M = 0.01          # object segmentation grid: bridges gaps of one cell
# Components with fewer points (at the 5 mm collision voxel, under ~5 cm^2 seen) are fragments
# of a partly hidden surface or depth-edge noise, not objects; within FRAGMENT_JOIN_M of the
# grasped object they are carried with it. A 6-point fragment inside a pile's outline made
# every LIFT there "collide" (bench_clutter pile, seed 7001).
MIN_OBJECT_POINTS = 20
FRAGMENT_JOIN_M = 0.03


@dataclass(frozen=True)
class HandEnvelope:
    """Hand and finger extents in the hand frame (z = approach) at full opening [m]."""

    palm_front_z: float        # the palm's face towards the object
    finger_corners: np.ndarray  # (16, 3): both fingers' box corners, hand frame

    @property
    def finger_tip_z(self) -> float:
        """The finger pads' far end."""
        return float(self.finger_corners[:, 2].max())

    @property
    def finger_half_thickness(self) -> float:
        return float(np.abs(self.finger_corners[:, 0]).max())

    def approach_span(self, geo: GraspGeometry) -> tuple[float, float]:
        """From the palm's face to the fingers' far end [m], along the approach from the
        contact, with the hand at geo's grasp pose."""
        hand_x0 = float((geo.grasp_pos - geo.contact) @ geo.approach)   # the hand origin
        return hand_x0 + self.palm_front_z, hand_x0 + self.finger_tip_z


def _box_corners(g: pin.GeometryObject) -> np.ndarray:
    """The 8 corners of a geometry's local AABB, in its own frame [m]."""
    lo, hi = g.geometry.aabb_local.min_, g.geometry.aabb_local.max_
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


class RobotCollisionModel:
    """The Panda's collision meshes, its self-collision pairs and the table box. Built once."""

    def __init__(self, kin: PandaKinematics, params: ExecutorParams):
        self.kin = kin
        self.params = params
        self.model = kin.model
        self.base = kin.collision_model.copy()
        self._convexify()
        names = [self.model.frames[g.parentFrame].name for g in self.base.geometryObjects]
        self.n_robot = len(names)
        self.hand_ids = [i for i, n in enumerate(names) if n in HAND_GROUP]
        self.arm_ids = [i for i, n in enumerate(names) if n not in HAND_GROUP]
        self.names = names
        self.self_pairs = self._non_adjacent_pairs()
        self.table_id = self._add_table("table", params.table_z_m)
        # The hand and fingers meet a table raised by hand_table_clearance_m: a plan whose
        # fingertips end a fraction of a mm above the table (the shallowest collision-free
        # rung of the depth ladder often does) presses them into it in the sim, whose
        # contact shapes are 1 mm larger, and on a robot whose table height is known to a
        # few mm; fingers pressed on the table cannot close.
        self.hand_table_id = self._add_table("table (within hand_table_clearance_m)",
                                             params.table_z_m + params.hand_table_clearance_m)
        for i, j in self.self_pairs:
            self.base.addCollisionPair(pin.CollisionPair(i, j))
        for i, n in enumerate(names):
            if n in HAND_GROUP:
                self.base.addCollisionPair(pin.CollisionPair(i, self.hand_table_id))
            elif n not in BASE_LINKS:
                self.base.addCollisionPair(pin.CollisionPair(i, self.table_id))
        self.envelope = self._hand_envelope()
        self.reach_m = self._joint_reach_m()

    def _add_table(self, name: str, top_z_m: float) -> int:
        """A box under the plane z = top_z_m, wider than the robot's reach."""
        box = coal.Box(2 * TABLE_HALF_EXTENT_M, 2 * TABLE_HALF_EXTENT_M, TABLE_THICKNESS_M)
        placement = pin.SE3(np.eye(3), np.array([0, 0, top_z_m - TABLE_THICKNESS_M / 2]))
        return self.base.addGeometryObject(pin.GeometryObject(name, 0, 0, placement, box))

    def _convexify(self) -> None:
        """Replaces each link mesh by its convex hull: twice as fast against octrees, and
        only ever larger than the mesh (conservative)."""
        for g in self.base.geometryObjects:
            g.geometry.buildConvexRepresentation(False)
            g.geometry = g.geometry.convex
            g.geometry.computeLocalAABB()

    def _non_adjacent_pairs(self) -> list[tuple[int, int]]:
        """All robot pairs except links on the same, parent/child or sibling joints."""
        parents = self.model.parents
        joints = [g.parentJoint for g in self.base.geometryObjects]
        pairs = []
        for i in range(self.n_robot):
            for j in range(i + 1, self.n_robot):
                a, b = joints[i], joints[j]
                if a == b or parents[a] == b or parents[b] == a or parents[a] == parents[b]:
                    continue
                pairs.append((i, j))
        return pairs

    def _hand_envelope(self) -> HandEnvelope:
        """Reads the palm and finger extents from the meshes, in the hand frame."""
        q = self.kin.full_q(self.kin.config.observation_q)
        T_hand_inv = np.linalg.inv(self.kin.fk(q))
        palm_z, fingers = -np.inf, []
        for i in self.hand_ids:
            corners = self.link_corners(i, q)
            local = corners @ T_hand_inv[:3, :3].T + T_hand_inv[:3, 3]
            if self.names[i] == "panda_hand":
                palm_z = local[:, 2].max()
            else:
                fingers.append(local)
        return HandEnvelope(float(palm_z), np.vstack(fingers))

    def _joint_reach_m(self) -> np.ndarray:
        """Per arm joint, a bound on how far any point of the links it carries lies from
        it [m], so no robot point moves more than sum(reach_m * |dq|) along a joint segment.

        Triangle inequality along the chain: each joint offset's length, each prismatic
        joint's full travel, then the farthest corner of the link's box from its joint.
        Configuration-free, hence conservative; a test checks it against sampled motions.
        """
        reach = np.zeros(7)
        for g in self.base.geometryObjects[:self.n_robot]:
            corners = _box_corners(g)
            r = float(np.linalg.norm(corners @ g.placement.rotation.T + g.placement.translation,
                                     axis=1).max())
            j = g.parentJoint
            while j > 0:
                if j <= 7:
                    reach[j - 1] = max(reach[j - 1], r)
                r += np.linalg.norm(self.model.jointPlacements[j].translation)
                if self.model.joints[j].shortname().startswith("JointModelP"):  # prismatic
                    iq = self.model.joints[j].idx_q
                    r += max(abs(self.model.lowerPositionLimit[iq]),
                             abs(self.model.upperPositionLimit[iq]))
                j = self.model.parents[j]
        return reach

    def link_corners(self, i: int, q9: np.ndarray) -> np.ndarray:
        """World corners of geometry i's local AABB at joint state q9."""
        corners = _box_corners(self.base.geometryObjects[i])
        T = self.placement(i, q9)
        return corners @ T[:3, :3].T + T[:3, 3]

    def placement(self, i: int, q9: np.ndarray) -> np.ndarray:
        g = self.base.geometryObjects[i]
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, q9)
        return (data.oMi[g.parentJoint] * g.placement).homogeneous

    def self_filter(self, points: np.ndarray, q: np.ndarray,
                    margin_m: float = SELF_FILTER_MARGIN_M) -> np.ndarray:
        """Drops cloud points inside any link's (inflated) box: the camera sees its own fingers."""
        q9 = self.kin.full_q(q)
        keep = np.ones(len(points), dtype=bool)
        for i in range(self.n_robot):
            g = self.base.geometryObjects[i]
            lo = g.geometry.aabb_local.min_ - margin_m
            hi = g.geometry.aabb_local.max_ + margin_m
            T = np.linalg.inv(self.placement(i, q9))
            local = points @ T[:3, :3].T + T[:3, 3]
            keep &= ~np.all((local >= lo) & (local <= hi), axis=1)
        return points[keep]


class SceneCloud:
    """The snapshot cloud as obstacles: table points dropped (the table is a box), voxelised."""

    def __init__(self, cloud_world: np.ndarray, params: ExecutorParams,
                 robot: RobotCollisionModel | None = None, q_snapshot: np.ndarray | None = None,
                 self_margin_m: float = SELF_FILTER_MARGIN_M):
        pts = np.asarray(cloud_world, dtype=float).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        pts = pts[voxel_first_indices(pts, params.collision_voxel_m)]
        pts = pts[pts[:, 2] > params.table_z_m + params.table_clearance_m]
        if robot is not None and q_snapshot is not None and len(pts):
            pts = robot.self_filter(pts, q_snapshot, self_margin_m)
        self.points = pts
        self.voxel_m = params.collision_voxel_m
        self.labels = grid_labels(pts, CLUSTER_VOXEL_M)  # one label per object
        self.full_octree = make_octree(pts, self.voxel_m)

    def grasp_region_mask(self, geo: GraspGeometry, env: HandEnvelope) -> np.ndarray:
        """Points between the open fingers at the grasp pose: where the hand may touch.

        In the grasp frame (x approach, y closing, z thickness), from the palm's face to the
        finger pads' end plus one voxel, inside the opening |y| <= 0.04, and within the
        finger's thickness plus one voxel (octree cells reach up to a voxel past a point).
        """
        rel = (self.points - geo.contact) @ geo.grasp_R
        x_lo, x_tip = env.approach_span(geo)
        x_hi = x_tip + self.voxel_m
        return ((rel[:, 0] >= x_lo) & (rel[:, 0] <= x_hi) & (np.abs(rel[:, 1]) <= FINGER_MAX_M)
                & (np.abs(rel[:, 2]) <= env.finger_half_thickness + self.voxel_m))

    def object_mask(self, region: np.ndarray) -> np.ndarray:
        """Every point connected to the grasp region, and the fragments next to it: the
        object that will be lifted."""
        labels = np.unique(self.labels[region])
        labels = labels[labels > 0]
        obj = np.isin(self.labels, labels) | region
        fragment = (np.bincount(self.labels)[self.labels] < MIN_OBJECT_POINTS) & ~obj
        if fragment.any() and obj.any():
            dist = cKDTree(self.points[obj]).query(self.points[fragment],
                                                   distance_upper_bound=FRAGMENT_JOIN_M)[0]
            joined = np.unique(self.labels[fragment][np.isfinite(dist)])
            obj |= np.isin(self.labels, joined[joined > 0])
        return obj


def make_octree(points: np.ndarray, voxel_m: float):
    return coal.makeOctree(np.ascontiguousarray(points, dtype=float), voxel_m) if len(points) else None


class AttachedObject:
    """Object points carried by the hand during LIFT, checked against the rest of the cloud."""

    def __init__(self, object_world: np.ndarray, T_hand_grasp: np.ndarray,
                 others_world: np.ndarray, voxel_m: float):
        inv = np.linalg.inv(T_hand_grasp)
        self.local = object_world @ inv[:3, :3].T + inv[:3, 3]
        self.voxel_m = voxel_m
        self.occupied = np.unique(self._keys(others_world))

    def _keys(self, points: np.ndarray) -> np.ndarray:
        """One int64 per voxel (21 bits an axis, offset so negative cells stay positive)."""
        k = np.floor(points / self.voxel_m).astype(np.int64) + (1 << 20)
        return (k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2]

    def collides(self, T_hand: np.ndarray) -> bool:
        if len(self.occupied) == 0 or len(self.local) == 0:
            return False
        keys = self._keys(self.local @ T_hand[:3, :3].T + T_hand[:3, 3])
        idx = np.minimum(np.searchsorted(self.occupied, keys), len(self.occupied) - 1)
        return bool((self.occupied[idx] == keys).any())


class CollisionWorld:
    """One collision query set: arm links vs `arm_cloud`, hand and fingers vs `hand_cloud`."""

    def __init__(self, robot: RobotCollisionModel, arm_octree, hand_octree,
                 attached: AttachedObject | None = None):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.gm = robot.base.copy()
        self.attached = attached
        self._add_cloud("cloud_arm", arm_octree, robot.arm_ids)
        self._add_cloud("cloud_hand", hand_octree, robot.hand_ids)
        self.gd = self.gm.createData()
        # The same pairs, in collision when closer than clearance_m: see too_close.
        self.clearance_m = robot.params.free_plan_verify_step_m / 2
        self.gd_clear = self.gm.createData()
        n = self.gm.ngeoms
        self.gd_clear.setSecurityMargins(self.gm, np.full((n, n), self.clearance_m))
        self.reach_m = robot.reach_m
        self._q9 = np.full(9, FINGER_MAX_M)
        self.checks = 0

    def _add_cloud(self, name: str, octree, link_ids: list[int]) -> None:
        if octree is None:
            return
        gid = self.gm.addGeometryObject(pin.GeometryObject(name, 0, 0, pin.SE3.Identity(), octree))
        for i in link_ids:
            self.gm.addCollisionPair(pin.CollisionPair(i, gid))

    def collides(self, q: np.ndarray) -> bool:
        return self._check(q, self.gd)

    def _attached_collides(self) -> bool:
        """The carried object at the hand pose of the last computeCollisions."""
        hand = self.data.oMi[self.model.frames[self.robot.kin.hand_id].parentJoint]
        return self.attached.collides((hand * self.model.frames[self.robot.kin.hand_id].placement)
                                      .homogeneous)

    def too_close(self, q: np.ndarray) -> bool:
        """Some robot link is within clearance_m of the cloud, the table or another link.
        The carried object, when there is one, is checked without clearance."""
        return self._check(q, self.gd_clear)

    def _check(self, q: np.ndarray, gd: pin.GeometryData) -> bool:
        self.checks += 1
        self._q9[:7] = q
        if pin.computeCollisions(self.model, self.data, self.gm, gd, self._q9, True):
            return True
        return self.attached is not None and self._attached_collides()

    def explain(self, q: np.ndarray) -> str:
        """Names the colliding pairs at q, for rejection reasons."""
        self._q9[:7] = q
        pin.computeCollisions(self.model, self.data, self.gm, self.gd, self._q9, False)
        hits = []
        for pair, res in zip(self.gm.collisionPairs, self.gd.collisionResults):
            if res.isCollision():
                a, b = self.gm.geometryObjects[pair.first], self.gm.geometryObjects[pair.second]
                hits.append(f"{a.name.removesuffix('_0')}-{b.name.removesuffix('_0')}")
        if not hits and self.attached is not None and self.collides(q):
            hits.append("carried object-cloud")
        return ", ".join(hits) if hits else "no collision"


@dataclass
class CandidateWorlds:
    """The three worlds of one candidate: free motion, approach line, lift line."""

    free: CollisionWorld
    approach: CollisionWorld
    lift: CollisionWorld
    object_points: np.ndarray
    other_points: np.ndarray
    n_region_points: int

    def carry(self, T_hand_grasp: np.ndarray) -> None:
        """Attaches the object to the hand at its grasp pose for the LIFT checks."""
        self.lift.attached = AttachedObject(self.object_points, T_hand_grasp, self.other_points,
                                            self.lift.robot.params.collision_voxel_m)


def candidate_worlds(robot: RobotCollisionModel, scene: SceneCloud,
                     geo: GraspGeometry) -> CandidateWorlds:
    """Free: everything counts. Approach: hand and fingers may enter their own grasp region,
    nowhere else. Lift: the object (everything connected to the region) travels with the
    hand, so it leaves the obstacle map and is checked as a carried body instead."""
    region = scene.grasp_region_mask(geo, robot.envelope)
    obj = scene.object_mask(region)
    free = CollisionWorld(robot, scene.full_octree, scene.full_octree)
    approach = CollisionWorld(robot, scene.full_octree, make_octree(scene.points[~region],
                                                                     scene.voxel_m))
    rest = scene.points[~obj]
    rest_oct = make_octree(rest, scene.voxel_m)
    lift = CollisionWorld(robot, rest_oct, rest_oct)
    return CandidateWorlds(free, approach, lift, scene.points[obj], rest, int(region.sum()))
