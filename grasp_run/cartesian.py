"""Straight Cartesian lines of the hand: waypoints <= step apart, seeded IK, jump + collision checks."""

from dataclasses import dataclass

import numpy as np

from grasp_run.collision_world import CollisionWorld
from grasp_run.free_motion import segment_steps
from grasp_run.ik import IkSolver
from grasp_run.params import ExecutorParams
from panda_description import PandaKinematics

LINE_IK_MAX_ITER = 30   # a 5 mm step from the previous solution converges in a few


@dataclass(frozen=True)
class LinePlan:
    """Joint waypoints along the line (first = q_start) and their hand positions, or why not."""

    waypoints: np.ndarray | None
    positions: np.ndarray | None
    reason: str

    @property
    def ok(self) -> bool:
        return self.waypoints is not None


def line_positions(p0: np.ndarray, p1: np.ndarray, step_m: float) -> np.ndarray:
    """Evenly spaced points p0..p1 inclusive, no two further apart than step_m."""
    n = max(1, int(np.ceil(np.linalg.norm(p1 - p0) / step_m - 1e-9)))
    return p0 + (p1 - p0) * (np.arange(n + 1)[:, None] / n)


def _first_collision(world: CollisionWorld, q_prev: np.ndarray, q: np.ndarray,
                     step_m: float) -> np.ndarray | None:
    """The first colliding state from q_prev (excluded) to q, checked no more than step_m
    of robot motion apart: a wrist or elbow can swing farther than the hand's own step."""
    n = segment_steps(world, q_prev, q, step_m)
    return next((s for s in (q_prev + (q - q_prev) * (k / n) for k in range(1, n + 1))
                 if world.collides(s)), None)


def plan_cartesian_line(kin: PandaKinematics, ik: IkSolver, world: CollisionWorld,
                        q_start: np.ndarray, p_end: np.ndarray, hand_R: np.ndarray,
                        params: ExecutorParams, label: str = "line") -> LinePlan:
    """Moves the hand in a straight line from FK(q_start) to p_end at fixed orientation."""
    q_prev = np.asarray(q_start, dtype=float)
    p0 = kin.fk(q_prev)[:3, 3]
    positions = line_positions(p0, np.asarray(p_end, float), params.cartesian_step_m)
    if world.collides(q_prev):
        return LinePlan(None, None, f"{label}: start state in collision ({world.explain(q_prev)})")
    waypoints = [q_prev]
    T = np.eye(4)
    T[:3, :3] = hand_R
    for i, p in enumerate(positions[1:], start=1):
        T[:3, 3] = p
        along_mm = np.linalg.norm(p - p0) * 1e3
        q = ik.solve_one(T, q_prev, LINE_IK_MAX_ITER)
        if q is None:
            return LinePlan(None, None, f"{label}: no IK at waypoint {i} ({along_mm:.0f} mm along)")
        jump = np.abs(q - q_prev).max()
        if jump > params.max_joint_jump_rad:
            return LinePlan(None, None, f"{label}: joint jump {jump:.2f} rad at waypoint {i} "
                                        f"({along_mm:.0f} mm along)")
        hit = _first_collision(world, q_prev, q, params.cartesian_step_m)
        if hit is not None:
            return LinePlan(None, None, f"{label}: collision at waypoint {i} ({along_mm:.0f} mm "
                                        f"along): {world.explain(hit)}")
        waypoints.append(q)
        q_prev = q
    return LinePlan(np.array(waypoints), positions, "ok")
