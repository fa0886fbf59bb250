"""Free joint-space motion: OMPL RRTConnect between two joint states, then path simplification."""

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from grasp_run.params import ExecutorParams
from panda_description import ARM_LIMITS

ou.setLogLevel(ou.LOG_WARN)  # OMPL's info lines per solve are noise in the node's log


class MotionWorld(Protocol):
    """What free motion needs of a collision world (CollisionWorld is one)."""

    reach_m: np.ndarray  # (7,) bound on any robot point's motion per radian of each joint [m]

    def collides(self, q: np.ndarray) -> bool: ...

    def too_close(self, q: np.ndarray) -> bool: ...


@dataclass(frozen=True)
class FreePlan:
    """Joint waypoints (N x 7, start and goal included) or the reason there are none."""

    waypoints: np.ndarray | None
    reason: str
    solve_s: float = 0.0
    checks: int = 0

    @property
    def ok(self) -> bool:
        return self.waypoints is not None


def _space(params: ExecutorParams) -> ob.RealVectorStateSpace:
    space = ob.RealVectorStateSpace(7)
    bounds = ob.RealVectorBounds(7)
    m = params.joint_limit_margin_rad
    for i in range(7):
        bounds.setLow(i, float(ARM_LIMITS.q_min[i] + m))
        bounds.setHigh(i, float(ARM_LIMITS.q_max[i] - m))
    space.setBounds(bounds)
    return space


def _state(space: ob.RealVectorStateSpace, q: np.ndarray):
    s = space.allocState()
    s[0:7] = [float(x) for x in q]  # nanobind wants explicit slices (open slices fail)
    return s


def _bisection_order(n: int) -> list[int]:
    """1..n, the end first and then midpoints coarse to fine: collisions show up early."""
    order, seen, level = [n], {0, n}, [(0, n)]
    while level:
        nxt = []
        for lo, hi in level:
            mid = (lo + hi) // 2
            if mid not in seen:
                seen.add(mid)
                order.append(mid)
            if mid - lo > 1:
                nxt.append((lo, mid))
            if hi - mid > 1:
                nxt.append((mid, hi))
        level = nxt
    return order


def motion_m(world: MotionWorld, a: np.ndarray, b: np.ndarray) -> float:
    """Bound on how far any robot point moves along the joint segment a->b [m]."""
    return float(np.abs(b - a) @ world.reach_m)


def segment_steps(world: MotionWorld, a: np.ndarray, b: np.ndarray, step_m: float) -> int:
    """Checks a->b needs so that no robot point moves more than step_m between two of them."""
    return max(1, int(np.ceil(motion_m(world, a, b) / step_m - 1e-9)))


@dataclass(frozen=True)
class EscapeZone:
    """Where the path may pass closer than the clearance: within escape_m of robot motion
    from an end that is itself close to something (fingers around an object after a
    failed close). RRTConnect explores and segment_clear verifies by this one rule."""

    close_ends: tuple[np.ndarray, ...] = ()
    escape_m: float = 0.0

    def contains(self, world: MotionWorld, q: np.ndarray) -> bool:
        return any(motion_m(world, q, e) <= self.escape_m for e in self.close_ends)


def segment_clear(world: MotionWorld, a: np.ndarray, b: np.ndarray, step_m: float,
                  zone: EscapeZone = EscapeZone()) -> bool:
    """Whether the straight joint segment a->b is safe to move along, a itself assumed checked.

    Its samples, no more than step_m of robot motion apart, must be collision-free and keep
    the world's clearance (step_m / 2): then nothing between two of them can touch. Inside
    the escape zone a sample may be closer, if collision-free; next to such a sample the
    segment is checked again at a quarter of step_m for plain collisions.
    """
    n = segment_steps(world, a, b, step_m)
    close = np.zeros(n + 1, dtype=bool)
    close[0] = zone.contains(world, a) and world.too_close(a)
    for i in _bisection_order(n):  # coarse to fine: most refusals come early
        q = a + (b - a) * (i / n)
        if not world.too_close(q):
            continue
        if not zone.contains(world, q) or world.collides(q):
            return False
        close[i] = True
    for i in np.flatnonzero(close[1:] | close[:-1]):
        p, q = a + (b - a) * (i / n), a + (b - a) * ((i + 1) / n)
        m = segment_steps(world, p, q, step_m / 4)
        if any(world.collides(p + (q - p) * (k / m)) for k in range(1, m)):
            return False
    return True


def shortcut(waypoints: np.ndarray, world: MotionWorld, step_m: float,
             zone: EscapeZone) -> np.ndarray | None:
    """Greedy shortcutting: from each kept vertex jump to the farthest one in straight
    sight. Every kept segment is verified at step_m; None if a raw segment fails."""
    kept, i, n = [waypoints[0]], 0, len(waypoints)
    while i < n - 1:
        for j in range(n - 1, i, -1):
            if segment_clear(world, waypoints[i], waypoints[j], step_m, zone):
                break
        else:
            return None
        kept.append(waypoints[j])
        i = j
    return np.array(kept)


def plan_free_motion(q_start: np.ndarray, q_goal: np.ndarray, world: MotionWorld,
                     params: ExecutorParams) -> FreePlan:
    """RRTConnect from q_start to q_goal in joint space, through `world`'s collision checks.

    The path keeps the world's clearance except in the escape zone (EscapeZone) of an end
    that is itself close to something; RRTConnect explores and segment_clear verifies by
    that rule.
    """
    q_start, q_goal = np.asarray(q_start, float), np.asarray(q_goal, float)
    for name, q in (("start", q_start), ("goal", q_goal)):
        if not ARM_LIMITS.within(q, tol=1e-6):
            return FreePlan(None, f"{name} state outside the joint limits")
        if world.collides(q):
            return FreePlan(None, f"{name} state in collision")
    step_m = params.free_plan_verify_step_m
    zone = EscapeZone(tuple(q for q in (q_start, q_goal) if world.too_close(q)),
                      params.free_plan_escape_m)
    if segment_clear(world, q_start, q_goal, step_m, zone):
        return FreePlan(np.vstack([q_start, q_goal]), "ok (direct)")
    space = _space(params)
    ss = og.SimpleSetup(space)
    counter = [0]

    def valid(state) -> bool:
        counter[0] += 1
        q = np.array(state[0:7])
        if zone.contains(world, q):
            return not world.collides(q)
        return not world.too_close(q)

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    # OMPL's resolution is a fraction of the space's extent. Explore coarse (like MoveIt's
    # longest_valid_segment_fraction), verify every kept segment fine while shortcutting,
    # and explore once more, finer, if no segment of the coarse path survives.
    for step_rad in (params.free_plan_check_step_rad, params.free_plan_retry_step_rad):
        si.setStateValidityCheckingResolution(step_rad / space.getMaximumExtent())
        ss.clear()
        ss.setPlanner(og.RRTConnect(si))
        ss.setStartAndGoalStates(_state(space, q_start), _state(space, q_goal))
        solved = ss.solve(params.free_plan_timeout_s)
        solve_s = ss.getLastPlanComputationTime()
        if not ss.haveExactSolutionPath():
            return FreePlan(None, f"RRTConnect found no path in {params.free_plan_timeout_s:.1f} s "
                                  f"({solved})", solve_s, counter[0])
        path = ss.getSolutionPath()
        raw = np.array([path.getState(i)[0:7] for i in range(path.getStateCount())])
        raw[0], raw[-1] = q_start, q_goal  # exact endpoints: the replay checks them bit for bit
        wp = shortcut(raw, world, step_m, zone)
        if wp is not None:
            return FreePlan(wp, "ok", solve_s, counter[0])
    return FreePlan(None, "RRTConnect's path failed the fine check (a collision, or closer than "
                          f"{step_m / 2 * 1e3:.0f} mm to something beyond "
                          f"{params.free_plan_escape_m:.2f} m of motion from a close end)",
                    solve_s, counter[0])
