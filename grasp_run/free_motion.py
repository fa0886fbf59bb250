"""Free joint-space motion: OMPL RRTConnect between two joint states, then path simplification."""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from grasp_run.params import ExecutorParams
from panda_description import ARM_LIMITS

ou.setLogLevel(ou.LOG_WARN)  # OMPL's info lines per solve are noise in the node's log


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


def segment_valid(collides: Callable[[np.ndarray], bool], a: np.ndarray, b: np.ndarray,
                  step_rad: float) -> bool:
    """Every interpolated state of the straight joint segment a->b (no joint moving more
    than step_rad between checks) is collision-free; a itself is assumed checked."""
    n = max(1, int(np.ceil(np.abs(b - a).max() / step_rad)))
    return not any(collides(a + (b - a) * (i / n)) for i in _bisection_order(n))


def shortcut(waypoints: np.ndarray, collides: Callable[[np.ndarray], bool],
             step_rad: float) -> np.ndarray | None:
    """Greedy shortcutting: from each kept vertex jump to the farthest one in straight
    sight. Every kept segment is verified at step_rad; None if a raw segment fails."""
    kept, i, n = [waypoints[0]], 0, len(waypoints)
    while i < n - 1:
        for j in range(n - 1, i, -1):
            if segment_valid(collides, waypoints[i], waypoints[j], step_rad):
                break
        else:
            return None
        kept.append(waypoints[j])
        i = j
    return np.array(kept)


def plan_free_motion(q_start: np.ndarray, q_goal: np.ndarray,
                     collides: Callable[[np.ndarray], bool],
                     params: ExecutorParams) -> FreePlan:
    """RRTConnect from q_start to q_goal in joint space; `collides(q)` is the world check."""
    q_start, q_goal = np.asarray(q_start, float), np.asarray(q_goal, float)
    for name, q in (("start", q_start), ("goal", q_goal)):
        if not ARM_LIMITS.within(q, tol=1e-6):
            return FreePlan(None, f"{name} state outside the joint limits")
        if collides(q):
            return FreePlan(None, f"{name} state in collision")
    if segment_valid(collides, q_start, q_goal, params.free_plan_verify_step_rad):
        return FreePlan(np.vstack([q_start, q_goal]), "ok (direct)")
    space = _space(params)
    ss = og.SimpleSetup(space)
    counter = [0]

    def valid(state) -> bool:
        counter[0] += 1
        return not collides(np.array(state[0:7]))

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    # Check resolution is a fraction of the space's extent: ask for free_plan_check_step_rad.
    # OMPL's resolution is a fraction of the space's extent. Plan coarse (like MoveIt's
    # longest_valid_segment_fraction), then verify every kept segment fine while shortcutting.
    for step in (params.free_plan_check_step_rad, params.free_plan_verify_step_rad):
        si.setStateValidityCheckingResolution(step / space.getMaximumExtent())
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
        wp = shortcut(raw, collides, params.free_plan_verify_step_rad)
        if wp is not None:
            return FreePlan(wp, "ok", solve_s, counter[0])
    return FreePlan(None, "RRTConnect's path failed the fine collision check", solve_s, counter[0])
