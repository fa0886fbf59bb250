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


def segment_clear(world: MotionWorld, a: np.ndarray, b: np.ndarray, step_m: float,
                  leaving: bool = False, arriving: bool = False) -> tuple[bool, bool]:
    """(ok, still leaving) for the straight joint segment a->b, a itself assumed checked.

    Its samples, no more than step_m of robot motion apart, must be collision-free and keep
    the world's clearance (step_m / 2): then nothing between two of them can touch. The arm
    may start or stop close to something, so two runs of samples need only be
    collision-free: those before the path's first clear sample (`leaving`, carried from
    segment to segment) and, when b ends the path (`arriving`), those after its last one.
    """
    n = segment_steps(world, a, b, step_m)
    close = np.zeros(n + 1, dtype=bool)
    first_clear, last_clear = n + 1, 0
    for i in _bisection_order(n):  # coarse to fine: most refusals come early
        q = a + (b - a) * (i / n)
        if not world.too_close(q):
            first_clear, last_clear = min(first_clear, i), max(last_clear, i)
        elif (((not leaving or first_clear < i) and (not arriving or last_clear > i))
              or world.collides(q)):
            return False, leaving
        else:
            close[i] = True
    lo = first_clear if leaving else 1
    hi = last_clear if arriving else n
    return not close[lo:hi + 1].any(), leaving and last_clear == 0


def shortcut(waypoints: np.ndarray, world: MotionWorld, step_m: float, start_close: bool,
             goal_close: bool) -> np.ndarray | None:
    """Greedy shortcutting: from each kept vertex jump to the farthest one in straight
    sight. Every kept segment is verified at step_m; None if a raw segment fails. A clear
    start or goal needs no run of close samples next to it (and refusals come early)."""
    kept, i, n = [waypoints[0]], 0, len(waypoints)
    leaving = start_close
    while i < n - 1:
        for j in range(n - 1, i, -1):
            ok, still_leaving = segment_clear(world, waypoints[i], waypoints[j], step_m,
                                              leaving, arriving=goal_close and j == n - 1)
            if ok:
                break
        else:
            return None
        kept.append(waypoints[j])
        i, leaving = j, still_leaving
    return np.array(kept)


def plan_free_motion(q_start: np.ndarray, q_goal: np.ndarray, world: MotionWorld,
                     params: ExecutorParams) -> FreePlan:
    """RRTConnect from q_start to q_goal in joint space, through `world`'s collision checks.

    Away from its two ends the path keeps the world's clearance. RRTConnect explores with
    it too, except within free_plan_escape_m of robot motion from an end that is itself
    close to something (fingers around an object); segment_clear verifies its path.
    """
    q_start, q_goal = np.asarray(q_start, float), np.asarray(q_goal, float)
    for name, q in (("start", q_start), ("goal", q_goal)):
        if not ARM_LIMITS.within(q, tol=1e-6):
            return FreePlan(None, f"{name} state outside the joint limits")
        if world.collides(q):
            return FreePlan(None, f"{name} state in collision")
    step_m = params.free_plan_verify_step_m
    start_close, goal_close = world.too_close(q_start), world.too_close(q_goal)
    if segment_clear(world, q_start, q_goal, step_m, start_close, goal_close)[0]:
        return FreePlan(np.vstack([q_start, q_goal]), "ok (direct)")
    space = _space(params)
    ss = og.SimpleSetup(space)
    close_ends = [q for q, close in ((q_start, start_close), (q_goal, goal_close)) if close]
    counter = [0]

    def valid(state) -> bool:
        counter[0] += 1
        q = np.array(state[0:7])
        if any(motion_m(world, q, e) <= params.free_plan_escape_m for e in close_ends):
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
        wp = shortcut(raw, world, step_m, start_close, goal_close)
        if wp is not None:
            return FreePlan(wp, "ok", solve_s, counter[0])
    return FreePlan(None, "RRTConnect's path failed the fine check (a collision, or closer than "
                          f"{step_m / 2 * 1e3:.0f} mm to something away from its two ends)",
                    solve_s, counter[0])
