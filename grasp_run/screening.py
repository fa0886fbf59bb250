"""Candidate screening: the first candidate whose width, hover, approach and
lift all pass, with its three trajectories planned; nothing moves here."""

import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_run.cartesian import LinePlan, plan_cartesian_line
from grasp_run.collision_world import CandidateWorlds, RobotCollisionModel, SceneCloud, candidate_worlds
from grasp_run.free_motion import FreePlan, plan_free_motion
from grasp_run.grasp_pose import GraspCandidateIn, GraspGeometry, grasp_depth, prepare
from grasp_run.grip import GripPlan, plan_grip
from grasp_run.ik import IkSolver
from grasp_run.params import ExecutorParams
from grasp_run.progress import PickProgress
from grasp_run.snapshot import Snapshot
from grasp_run.table_rise import pad_cover_m, table_rise_m
from grasp_run.timing import Trajectory, time_joint_path, time_smooth_path
from grasp_run.width_scan import WidthResult, measure_width
from panda_description import TCP_FRAME, PandaKinematics

MAX_HOVER_SOLUTIONS = 4   # IK branches tried per candidate before giving it up
CENTRE_MIN_SHIFT_M = 0.001  # a grasp this close to its width's middle is left where it is
# How far a failure got, to report the most telling reason of a candidate's hover branches.
STAGE_RANK = {"hover": 0, "approach": 1, "lift": 2, "free path": 3}


def depth_ladder(depth_m: float, params: ExecutorParams) -> list[float]:
    """The candidate's depth, then shallower by depth_backoff_step_m, ending at min_depth_m.

    The last rung is min_depth_m itself even off the step grid: on an object only ~15 mm
    tall a 10 mm grasp puts the fingertips within a few mm of the table, 5 mm does not."""
    depths = [depth_m]
    while depths[-1] - params.depth_backoff_step_m >= params.min_depth_m - 1e-9:
        depths.append(depths[-1] - params.depth_backoff_step_m)
    if depths[-1] > params.min_depth_m + 1e-9:
        depths.append(params.min_depth_m)
    return depths


def tilts_towards_vertical(R: np.ndarray, step_deg: float) -> list[tuple[float, np.ndarray]]:
    """(angle [deg], rotation) pairs: grasp R turned about its closing axis (column 1), step_deg
    at a time, so that its approach (column 0) comes closer to straight down (world -z),
    ending at the most vertical approach that closing axis allows. Empty when the approach
    is already within a degree of it, the closing axis is vertical, or step_deg is 0.

    Why: on an object under 2 cm tall a tilted approach brings the lower finger into the
    table before the fingertips reach the object's sides, however shallow the grasp. Turned
    about the closing axis the pads still close on the same line through the same contact,
    so the measured width holds, and a vertical approach keeps both fingers above the table."""
    b = R[:, 1]
    down = np.array([0.0, 0.0, -1.0])
    target = down - (down @ b) * b
    if step_deg <= 0 or np.linalg.norm(target) < 1e-6:
        return []
    target /= np.linalg.norm(target)
    a = R[:, 0]
    phi = float(np.arctan2(np.cross(a, target) @ b, a @ target))   # signed, about b
    if abs(phi) < np.radians(1.0):
        return []
    angles = list(np.arange(np.radians(step_deg), abs(phi) - 1e-9, np.radians(step_deg))) + [abs(phi)]
    return [(float(np.degrees(t)), Rotation.from_rotvec(b * np.sign(phi) * t).as_matrix() @ R)
            for t in angles]


@dataclass
class CandidateRecord:
    """One candidate's screening outcome: the stage that rejected it and why (or 'selected')."""

    index: int
    score: float
    width_net_m: float
    stage: str = "selected"
    reason: str = "ok"
    width: WidthResult | None = None
    times_s: dict[str, float] = field(default_factory=dict)
    centred_m: float = 0.0    # how far the contact was moved along the closing axis

    def line(self) -> str:
        w = f"{self.width.width_m * 1e3:.1f} mm" if self.width and self.width.ok else "-"
        if self.width and self.width.ok and self.width.piece_only:
            w += " on the grasped piece alone"
        if self.centred_m:
            w += f", centred {self.centred_m * 1e3:+.1f} mm along the closing axis"
        return (f"#{self.index} (score {self.score:.3f}, width measured {w}, net "
                f"{self.width_net_m * 1e3:.1f} mm): {self.stage}: {self.reason}")


@dataclass(frozen=True)
class Selection:
    """The chosen candidate with the three trajectories that will be replayed unchanged."""

    index: int
    candidate: GraspCandidateIn
    geometry: GraspGeometry
    hand_R: np.ndarray
    width_m: float
    grip: GripPlan
    pre_grasp: Trajectory
    approach: Trajectory
    lift: Trajectory
    approach_line: LinePlan
    lift_line: LinePlan

    def tcp_paths(self, kin: PandaKinematics) -> dict[str, np.ndarray]:
        """Where the grasp point between the fingertips goes [m, base frame] along each of the
        three planned motions, by stage name: what a viewer draws before the arm moves."""
        stages = (("PRE_GRASP", self.pre_grasp), ("APPROACH", self.approach), ("LIFT", self.lift))
        return {name: np.array([kin.fk(q, TCP_FRAME)[:3, 3] for q in traj.positions])
                for name, traj in stages}


@dataclass
class ScreeningResult:
    selection: Selection | None
    records: list[CandidateRecord]
    n_total: int
    elapsed_s: float

    def report(self) -> str:
        head = (f"candidate #{self.selection.index} selected" if self.selection else
                f"no feasible candidate: tried {len(self.records)} of {self.n_total}")
        body = "\n".join(r.line() for r in self.records)
        return f"{head} in {self.elapsed_s:.2f} s (the arm did not move while screening)\n{body}"


@dataclass
class _Branch:
    """One hover IK solution and how far it got."""

    hand_R: np.ndarray
    q_hover: np.ndarray
    stage: str = "hover"
    reason: str = ""


class Planner:
    """Owns the robot models (built once); screens snapshots and plans free motions."""

    def __init__(self, params: ExecutorParams, kin: PandaKinematics | None = None):
        self.params = params
        self.kin = kin or PandaKinematics()
        self.ik = IkSolver(self.kin, params)
        self.robot = RobotCollisionModel(self.kin, params)
        self._progress, self._n_screened = PickProgress(), 0    # of the screening in progress

    def scene(self, snap: Snapshot) -> SceneCloud:
        return SceneCloud(snap.cloud_world, self.params, self.robot, snap.q_start)

    def select_candidate(self, snap: Snapshot, progress: PickProgress | None = None,
                         max_candidates: int | None = None) -> ScreeningResult:
        """Screens the first max_candidates (default: the parameter) in score order.
        progress gets WIDTH and SCREENING per candidate; its check() may raise Cancelled
        between steps (nothing has moved)."""
        t0 = time.perf_counter()
        self._progress = progress or PickProgress()
        scene = self.scene(snap)
        limit = self.params.max_candidates if max_candidates is None else max_candidates
        n = self._n_screened = min(len(snap.candidates), max(1, limit))
        records = []
        for k in range(n):
            record, selection = self._screen_one(k, snap, scene)
            records.append(record)
            if selection is not None:
                return ScreeningResult(selection, records, len(snap.candidates),
                                       time.perf_counter() - t0)
        return ScreeningResult(None, records, len(snap.candidates), time.perf_counter() - t0)

    def _screen_one(self, k: int, snap: Snapshot,
                    scene: SceneCloud) -> tuple[CandidateRecord, Selection | None]:
        """The candidate at its own depth, then shallower while only the approach fails: a
        deep grasp on a flat top brings the palm within a voxel of the object, the same
        contact held less deep does not. Still blocked at the shallowest depth: the same
        ladder with the approach turned towards vertical (tilts_towards_vertical). Each
        ladder ends with the hand raised off the table when that is what still blocks it
        (table_rise.py)."""
        c = snap.candidates[k]
        rec = CandidateRecord(k, c.score, c.width_net_m)
        selection, note = self._screen_depths(k, c, snap, scene, rec)
        if selection is None and rec.stage == "approach":
            untilted = rec.reason + note
            tilts = tilts_towards_vertical(c.R, self.params.tilt_step_deg)
            for angle, R in tilts:
                selection, note = self._screen_depths(k, replace(c, R=R), snap, scene, rec)
                note += f" (approach turned {angle:.0f} deg towards vertical)"
                if selection is not None or rec.stage != "approach":
                    break
            if selection is None and tilts:
                note += f"; untilted: {untilted}"
        rec.reason += note
        return rec, selection

    def _screen_depths(self, k: int, c: GraspCandidateIn, snap: Snapshot, scene: SceneCloud,
                       rec: CandidateRecord) -> tuple[Selection | None, str]:
        """The depth ladder of one candidate pose: (selection or None, a note on the depth
        the record ended at)."""
        nominal = grasp_depth(c.depth_m, self.params)
        for depth in depth_ladder(nominal, self.params):
            selection = self._screen_at_depth(k, replace(c, depth_m=depth), snap, scene, rec)
            if selection is not None or rec.stage != "approach":
                break
        note = f" (depth backed off {nominal * 1e3:.0f} -> {depth * 1e3:.0f} mm)" if depth != nominal else ""
        if selection is None and rec.stage == "approach" and self.params.table_rise_max_m > 0:
            selection, raised = self._screen_raised(k, replace(c, depth_m=depth), snap, scene, rec)
            note += raised
        return selection, note

    def _screen_raised(self, k: int, c: GraspCandidateIn, snap: Snapshot, scene: SceneCloud,
                       rec: CandidateRecord) -> tuple[Selection | None, str]:
        """c, at the ladder's shallowest depth, with the hand raised until the fingers clear
        the table: (selection or None, a note). On failure the record keeps the shallowest
        rung's outcome, since it says what blocked the grasp as proposed."""
        geo, _ = prepare(c, self.params)
        rise = table_rise_m(geo, self.robot.envelope, self.params)
        if rise == 0.0:
            return None, ""          # the fingers clear the table: something else blocks it
        if not np.isfinite(rise):
            return None, "; backing off along this approach would not lift the fingers off the table"
        if rise > self.params.table_rise_max_m:
            return None, (f"; the fingers would clear the table {rise * 1e3:.1f} mm further "
                          f"back, more than table_rise_max_m")
        kept = (rec.stage, rec.reason, rec.width, rec.centred_m)
        selection = self._screen_at_depth(k, c, snap, scene, rec, rise)
        if selection is not None:
            return selection, f" (hand raised {rise * 1e3:.1f} mm so the fingers clear the table)"
        tried = f"{rec.stage}: {rec.reason}"
        rec.stage, rec.reason, rec.width, rec.centred_m = kept
        return None, f"; raised {rise * 1e3:.1f} mm off the table: {tried}"

    def _screen_at_depth(self, k: int, c: GraspCandidateIn, snap: Snapshot, scene: SceneCloud,
                         rec: CandidateRecord, rise_m: float = 0.0) -> Selection | None:
        rec.stage, rec.reason = "selected", "ok"
        clock = time.perf_counter()

        def lap(name: str) -> None:
            nonlocal clock
            now = time.perf_counter()
            rec.times_s[name] = rec.times_s.get(name, 0.0) + now - clock
            clock = now

        n = self._n_screened
        self._progress.enter("WIDTH", k + 1, n)
        geo, why = prepare(c, self.params, rise_m)
        if geo is None:
            rec.stage, rec.reason = "orientation", why
            return None
        rec.width = measure_width(snap.cloud_world, geo.grasp_R, geo.contact, geo.depth_m,
                                  self.params)
        rec.centred_m = 0.0
        if self.params.centre_on_width:
            c, geo = self._centre_on_width(c, geo, snap, rec)
        lap("width")
        if not rec.width.ok:
            rec.stage, rec.reason = "width", rec.width.reason
            return None
        if rise_m > 0:
            cover = pad_cover_m(snap.cloud_world, geo, self.robot.envelope, rec.width.width_m,
                                self.params)
            if cover < self.params.table_rise_min_cover_m:
                rec.stage = "width"
                rec.reason = (f"the raised pads reach only {cover * 1e3:.1f} mm below the "
                              f"object's top, less than table_rise_min_cover_m")
                return None
        self._progress.enter("SCREENING", k + 1, n)
        worlds = candidate_worlds(self.robot, scene, geo)
        lap("worlds")
        tried: list[_Branch] = []
        why = "no IK solution for the hover pose within the joint limits"
        # Seeded IK first (snapshot and observation pose): random restarts cost ~10x more
        # and are only worth it when the nearby branches fail.
        for n_random in (0, self.params.ik_random_seeds):
            branches, why = self._hover_branches(geo, worlds, snap.q_start, n_random, tried)
            for b in branches[:MAX_HOVER_SOLUTIONS]:
                self._progress.check()
                tried.append(b)
                selection = self._plan_branch(k, c, geo, rec.width, worlds, b, snap.q_start)
                if selection is not None:
                    lap("plan")
                    return selection
        lap("plan")
        if not tried:
            rec.stage, rec.reason = "hover", why
            return None
        worst = max(tried, key=lambda b: STAGE_RANK[b.stage])
        rec.stage = "hover" if worst.stage == "free path" else worst.stage
        rec.reason = worst.reason
        return None

    def _centre_on_width(self, c: GraspCandidateIn, geo: GraspGeometry, snap: Snapshot,
                         rec: CandidateRecord) -> tuple[GraspCandidateIn, GraspGeometry]:
        """The candidate moved along its closing axis to the middle of its measured width,
        when that is at least CENTRE_MIN_SHIFT_M away and the width measured there holds;
        else the candidate as it was. The close command and the grip checks assume both
        fingers meet the object at half the width: a grasp 10 mm off the middle of a 63 mm
        box put one finger on its top edge (the approach stalled), and on narrower objects
        one finger touched early and the close was judged blocked."""
        shift = rec.width.centre_m
        if shift is None or abs(shift) < CENTRE_MIN_SHIFT_M:
            return c, geo
        moved = replace(c, t=np.asarray(c.t, dtype=float) + shift * geo.closing)
        moved_geo, _ = prepare(moved, self.params, geo.rise_m)
        width = measure_width(snap.cloud_world, moved_geo.grasp_R, moved_geo.contact,
                              moved_geo.depth_m, self.params)
        if not width.ok:
            return c, geo
        rec.width, rec.centred_m = width, shift
        return moved, moved_geo

    def _hover_branches(self, geo: GraspGeometry, worlds: CandidateWorlds, q_start: np.ndarray,
                        n_random: int, tried: list[_Branch]) -> tuple[list[_Branch], str]:
        """New collision-free IK solutions for the hover pose (both hand flips), nearest first."""
        branches, n_ik, hits = [], 0, []
        seeds = [q_start, self.kin.config.observation_q]
        for hand_R in geo.hand_rotations():
            for q in self.ik.solve(geo.pose(hand_R, geo.hover_pos), seeds, n_random):
                if any(np.abs(q - b.q_hover).max() < 0.05 for b in tried):
                    continue
                n_ik += 1
                if worlds.free.collides(q):
                    hits.append(worlds.free.explain(q))
                else:
                    branches.append(_Branch(hand_R, q))
        branches.sort(key=lambda b: float(np.abs(b.q_hover - q_start).sum()))
        if n_ik == 0:
            return [], "no IK solution for the hover pose within the joint limits"
        if not branches:
            return [], f"all {n_ik} hover IK solutions collide ({hits[0]})"
        return branches, "ok"

    def _plan_branch(self, k: int, c: GraspCandidateIn, geo: GraspGeometry, width: WidthResult,
                     worlds: CandidateWorlds, b: _Branch, q_start: np.ndarray) -> Selection | None:
        approach = plan_cartesian_line(self.kin, self.ik, worlds.approach, b.q_hover,
                                       geo.grasp_pos, b.hand_R, self.params, "approach")
        if not approach.ok:
            b.stage, b.reason = "approach", approach.reason
            return None
        q_grasp = approach.waypoints[-1]
        worlds.carry(self.kin.fk(q_grasp))
        lift = plan_cartesian_line(self.kin, self.ik, worlds.lift, q_grasp, geo.lift_pos,
                                   b.hand_R, self.params, "lift")
        if not lift.ok:
            b.stage, b.reason = "lift", lift.reason
            return None
        free: FreePlan = plan_free_motion(q_start, b.q_hover, worlds.free, self.params)
        if not free.ok:
            b.stage, b.reason = "free path", f"free motion to the hover pose: {free.reason}"
            return None
        return Selection(
            index=k, candidate=c, geometry=geo, hand_R=b.hand_R, width_m=width.width_m,
            grip=plan_grip(width.width_m, self.params),
            pre_grasp=time_joint_path(free.waypoints, self.params),
            approach=time_smooth_path(approach.waypoints, self.params),
            lift=time_smooth_path(lift.waypoints, self.params),
            approach_line=approach, lift_line=lift)

    def plan_to_joint_goal(self, cloud_world: np.ndarray, q_start: np.ndarray,
                           q_goal: np.ndarray, self_margin_m: float) -> tuple[Trajectory | None, str]:
        """A collision-checked free motion (for /grasp_run/reset)."""
        from grasp_run.collision_world import CollisionWorld
        scene = SceneCloud(cloud_world, self.params, self.robot, q_start, self_margin_m)
        world = CollisionWorld(self.robot, scene.full_octree, scene.full_octree)
        plan = plan_free_motion(q_start, q_goal, world, self.params)
        if not plan.ok:
            return None, plan.reason
        return time_joint_path(plan.waypoints, self.params), "ok"
