"""Trajectory validation and interpolation for the arm, gripper goals for the hand (no ROS, no pybullet)."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from panda_description import ARM_JOINTS, ARM_LIMITS, FINGER_EFFORT_MAX_N, FINGER_MAX_M


class TrajectoryError(ValueError):
    """A trajectory that must not be executed; str() names the problem."""


@dataclass
class TrajPoint:
    """One waypoint as received: time from start [s]; positions (rad or m) in the message's
    joint order; velocities, accelerations, efforts may be empty."""

    t: float
    positions: list[float]
    velocities: list[float] = field(default_factory=list)
    accelerations: list[float] = field(default_factory=list)
    effort: list[float] = field(default_factory=list)


@dataclass
class Trajectory:
    """A validated trajectory in the controller's joint order. times [s] relative to start,
    strictly increasing; positions (K, n); velocities/accelerations (K, n) or None."""

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    efforts: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.times[-1])


def _column(points, attr, order, n_msg, k_name) -> np.ndarray | None:
    """Stacks one optional per-point field (all points or none), reordered; None if absent."""
    rows = [getattr(pt, attr) for pt in points]
    if all(len(r) == 0 for r in rows):
        return None
    for i, r in enumerate(rows):
        if len(r) != n_msg:
            raise TrajectoryError(f"point {i}: {len(r)} {k_name} for {n_msg} joint names "
                                  f"(give all or none)")
    a = np.asarray(rows, dtype=float)[:, order]
    if not np.all(np.isfinite(a)):
        i = int(np.argwhere(~np.isfinite(a))[0, 0])
        raise TrajectoryError(f"point {i}: {k_name} contain NaN or Inf")
    return a


def validate_trajectory(joint_names, points, expected=ARM_JOINTS, q_min=ARM_LIMITS.q_min,
                        q_max=ARM_LIMITS.q_max, require_all: bool = True,
                        tol: float = 1e-6) -> tuple[Trajectory, list[int]]:
    """Checks a received trajectory and returns it in `expected` joint order plus the
    indices (into `expected`) of the joints it commands.

    Refused (TrajectoryError naming the problem): no points; unknown, duplicate or (when
    require_all) missing joint names; a point with the wrong number of positions; NaN/Inf
    anywhere; time_from_start negative or not strictly increasing; a position outside
    [q_min, q_max] (+- tol).
    """
    names = list(joint_names)
    if not names:
        raise TrajectoryError("no joint names")
    unknown = [n for n in names if n not in expected]
    if unknown:
        raise TrajectoryError(f"unknown joint name(s) {unknown}; expected {list(expected)}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise TrajectoryError(f"duplicate joint name(s) {dup}")
    missing = [n for n in expected if n not in names]
    if require_all and missing:
        raise TrajectoryError(f"missing joint name(s) {missing}")
    if len(points) == 0:
        raise TrajectoryError("no points")
    n = len(names)
    order = [names.index(e) for e in expected if e in names]
    cmd_idx = [i for i, e in enumerate(expected) if e in names]
    for i, pt in enumerate(points):
        if len(pt.positions) != n:
            raise TrajectoryError(f"point {i}: {len(pt.positions)} positions for {n} joint names")
    times = np.array([pt.t for pt in points], dtype=float)
    if not np.all(np.isfinite(times)):
        raise TrajectoryError("time_from_start is NaN or Inf")
    if times[0] < 0:
        raise TrajectoryError(f"point 0: negative time_from_start {times[0]:.6f} s")
    bad = np.nonzero(np.diff(times) <= 0)[0]
    if bad.size:
        i = int(bad[0]) + 1
        raise TrajectoryError(f"time_from_start not strictly increasing at point {i} "
                              f"({times[i - 1]:.6f} s then {times[i]:.6f} s)")
    pos = np.asarray([pt.positions for pt in points], dtype=float)[:, order]
    if not np.all(np.isfinite(pos)):
        i = int(np.argwhere(~np.isfinite(pos))[0, 0])
        raise TrajectoryError(f"point {i}: positions contain NaN or Inf")
    lo, hi = np.asarray(q_min)[cmd_idx], np.asarray(q_max)[cmd_idx]
    out = (pos < lo - tol) | (pos > hi + tol)
    if out.any():
        i, j = (int(x) for x in np.argwhere(out)[0])
        name = expected[cmd_idx[j]]
        raise TrajectoryError(f"point {i}: {name} = {pos[i, j]:.4f} outside its limits "
                              f"[{lo[j]:.4f}, {hi[j]:.4f}]")
    vel = _column(points, "velocities", order, n, "velocities")
    acc = _column(points, "accelerations", order, n, "accelerations")
    eff = _column(points, "effort", order, n, "efforts")
    return Trajectory(times, pos, vel, acc, eff), cmd_idx


def _hermite(t, T, p0, p1, v0, v1):
    """Cubic Hermite on [0, T]: position and velocity at t."""
    s = t / T
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    d00, d10, d01, d11 = (6 * s**2 - 6 * s) / T, 3 * s**2 - 4 * s + 1, (-6 * s**2 + 6 * s) / T, 3 * s**2 - 2 * s
    q = h00 * p0 + h10 * T * v0 + h01 * p1 + h11 * T * v1
    dq = d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1
    return q, dq


def _quintic(t, T, p0, p1, v0, v1, a0, a1):
    """Quintic with position, velocity, acceleration given at both ends."""
    c0, c1, c2 = p0, v0, a0 / 2
    h = p1 - p0 - v0 * T - a0 * T**2 / 2
    dv = v1 - v0 - a0 * T
    da = a1 - a0
    c3 = (10 * h - 4 * dv * T + da * T**2 / 2) / T**3
    c4 = (-15 * h + 7 * dv * T - da * T**2) / T**4
    c5 = (6 * h - 3 * dv * T + da * T**2 / 2) / T**5
    q = c0 + c1 * t + c2 * t**2 + c3 * t**3 + c4 * t**4 + c5 * t**5
    dq = c1 + 2 * c2 * t + 3 * c3 * t**2 + 4 * c4 * t**3 + 5 * c5 * t**4
    return q, dq


class TrajectoryFollower:
    """Samples a validated trajectory in time.

    t_start [s] is the instant time_from_start counts from. If the first point is later
    than 0, a segment from the state at t_start (q_now, dq_now) to it is prepended, as
    ros2_control's joint_trajectory_controller does. Interpolation per segment: quintic
    when every point has velocities and accelerations, cubic Hermite when velocities,
    else linear. After the last point it holds the last position with zero velocity.
    """

    def __init__(self, traj: Trajectory, t_start: float, q_now: np.ndarray, dq_now: np.ndarray | None = None):
        self.t_start = float(t_start)
        times, pos = traj.times, traj.positions
        vel, acc = traj.velocities, traj.accelerations
        n = pos.shape[1]
        if times[0] > 0:
            q_now = np.asarray(q_now, float)
            dq_now = np.zeros(n) if dq_now is None else np.asarray(dq_now, float)
            times = np.concatenate([[0.0], times])
            pos = np.vstack([q_now, pos])
            if vel is not None:
                vel = np.vstack([dq_now, vel])
            if acc is not None:
                acc = np.vstack([np.zeros(n), acc])
        self.times, self.pos, self.vel, self.acc = times, pos, vel, acc
        self.mode = "quintic" if (vel is not None and acc is not None) else "cubic" if vel is not None else "linear"

    @property
    def t_end(self) -> float:
        return self.t_start + float(self.times[-1])

    def done(self, t: float) -> bool:
        return t >= self.t_end

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired positions and velocities at absolute time t [s]."""
        tau = t - self.t_start
        times = self.times
        if tau <= times[0]:
            return self.pos[0].copy(), np.zeros(self.pos.shape[1]) if self.vel is None else self.vel[0].copy()
        if tau >= times[-1]:
            return self.pos[-1].copy(), np.zeros(self.pos.shape[1])
        k = int(np.searchsorted(times, tau, side="right")) - 1
        T = times[k + 1] - times[k]
        u = tau - times[k]
        p0, p1 = self.pos[k], self.pos[k + 1]
        if self.mode == "linear":
            return p0 + (p1 - p0) * (u / T), (p1 - p0) / T
        if self.mode == "cubic":
            return _hermite(u, T, p0, p1, self.vel[k], self.vel[k + 1])
        return _quintic(u, T, p0, p1, self.vel[k], self.vel[k + 1], self.acc[k], self.acc[k + 1])


class ArmController:
    """Holds the arm's active trajectory; a new one replaces the running one."""

    def __init__(self, q_hold: np.ndarray):
        self.follower: TrajectoryFollower | None = None
        self.q_hold = np.asarray(q_hold, float).copy()

    def hold(self, q: np.ndarray):
        self.follower = None
        self.q_hold = np.asarray(q, float).copy()

    def start(self, traj: Trajectory, t_start: float, q_now, dq_now=None):
        self.follower = TrajectoryFollower(traj, t_start, q_now, dq_now)

    def command(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired (q, dq) of the 7 arm joints at sim time t [s]."""
        if self.follower is None:
            return self.q_hold.copy(), np.zeros(7)
        q, dq = self.follower.sample(t)
        if self.follower.done(t):
            self.hold(q)
        return q, dq


STALL_GAP_M = 0.0005   # a gap that moves less than this over the stall window has stalled


def gripper_goal_problem(gap_m: float, max_effort_n: float) -> str | None:
    """Why a gripper goal must not run (NaN or Inf in it), or None."""
    for name, v in (("command.position", gap_m), ("command.max_effort", max_effort_n)):
        if not math.isfinite(v):
            return f"{name} is {v}"
    return None


@dataclass(frozen=True)
class GripperState:
    """A GripperCommand result or feedback: gap [m], mean |finger effort| [N], the two flags."""

    gap_m: float
    effort_n: float
    stalled: bool = False
    reached_goal: bool = False

    @property
    def finished(self) -> bool:
        return self.stalled or self.reached_goal


@dataclass
class _Ramp:
    """Finger targets moving linearly from start to end (m, per finger) at speed_mps."""

    start_m: np.ndarray
    end_m: np.ndarray
    t0_s: float
    speed_mps: float

    def at(self, t_s: float) -> np.ndarray:
        d = self.end_m - self.start_m
        return self.start_m + np.sign(d) * np.minimum(np.abs(d), max(t_s - self.t0_s, 0.0) * self.speed_mps)


class HandController:
    """GripperCommand goals as finger targets (m each, 0..0.04) and a force limit [N] per finger.

    The targets ramp at speed_mps per finger so the fingers do not slam into an object; the
    ramp starts at the current target, or where the fingers are when the target lies behind
    them (a target pressed into a grasped object would otherwise hold them for the time the
    ramp needs to come back to the object). A goal ends reached (gap within
    goal_tolerance_m) or stalled (gap moved < STALL_GAP_M over stall_timeout_s); after either
    the targets keep their ramp, so a stalled grasp keeps squeezing.
    """

    def __init__(self, default_force_n: float = FINGER_EFFORT_MAX_N, speed_mps: float = 0.05,
                 goal_tolerance_m: float = 0.002, stall_timeout_s: float = 0.4,
                 open_m: float = FINGER_MAX_M):
        self.default_force_n = float(default_force_n)
        self.speed_mps = float(speed_mps)
        self.goal_tolerance_m = float(goal_tolerance_m)
        self.stall_timeout_s = float(stall_timeout_s)
        self.reset(open_m)

    @property
    def active(self) -> bool:
        """A goal is being evaluated."""
        return self.goal_gap_m is not None

    def reset(self, open_m: float = FINGER_MAX_M) -> None:
        """Scene reset: fingers open at the default force, no goal."""
        self.ramp = _Ramp(np.full(2, open_m), np.full(2, open_m), 0.0, self.speed_mps)
        self.force_n = self.default_force_n
        self.goal_gap_m: float | None = None
        self.samples: deque[tuple[float, float]] = deque()
        self.state = GripperState(2 * open_m, 0.0)

    def start(self, gap_m: float, max_effort_n: float, t_s: float, fingers_now_m) -> None:
        """A new goal: gap [m] between the fingers, force per finger [N] (<= 0: the default)."""
        self.goal_gap_m = float(np.clip(gap_m, 0.0, 2 * FINGER_MAX_M))
        force = max_effort_n if max_effort_n > 0 else self.default_force_n
        self.force_n = float(min(force, FINGER_EFFORT_MAX_N))
        end = np.full(2, self.goal_gap_m / 2)
        now = np.clip(np.asarray(fingers_now_m, float), 0.0, FINGER_MAX_M)
        target = self.ramp.at(t_s)
        opening = end > target
        start = np.where(opening, np.maximum(target, now), np.minimum(target, now))
        self.ramp = _Ramp(start, end, float(t_s), self.speed_mps)
        self.samples.clear()
        # no flags from the last goal: a goal preempted before its first sample reports this
        self.state = GripperState(float(np.sum(now)), self.state.effort_n)

    def command(self, t_s: float) -> tuple[np.ndarray, float]:
        """Finger targets (2,) [m] and the force limit per finger [N] at sim time t_s."""
        return np.clip(self.ramp.at(t_s), 0.0, FINGER_MAX_M), self.force_n

    def hold_here(self, fingers_now_m) -> None:
        """Cancel: the fingers hold where they are, at the same force; no goal."""
        here = np.clip(np.asarray(fingers_now_m, float), 0.0, FINGER_MAX_M)
        self.ramp = _Ramp(here, here.copy(), 0.0, self.speed_mps)
        self.goal_gap_m = None

    def observe(self, t_s: float, fingers_m, efforts_n) -> GripperState:
        """Evaluates the goal on one measured sample; a finished goal is no longer active."""
        gap = float(np.sum(fingers_m))
        effort = float(np.mean(np.abs(efforts_n)))
        if not self.active:
            self.state = GripperState(gap, effort)
            return self.state
        reached = abs(gap - self.goal_gap_m) <= self.goal_tolerance_m
        self.state = GripperState(gap, effort, not reached and self._stalled(t_s, gap), reached)
        if self.state.finished:
            self.goal_gap_m = None
        return self.state

    def _stalled(self, t_s: float, gap_m: float) -> bool:
        """The gap has moved < STALL_GAP_M over a stall window that lies wholly inside the goal."""
        self.samples.append((t_s, gap_m))
        since = t_s - self.stall_timeout_s + 1e-9
        # Keep one sample at or before the window's start: the samples are this goal's only,
        # so it proves the window is covered since the goal began.
        while len(self.samples) > 1 and self.samples[1][0] <= since:
            self.samples.popleft()
        if self.samples[0][0] > since:
            return False
        gaps = [g for _, g in self.samples]
        return max(gaps) - min(gaps) < STALL_GAP_M


def time_from_msg(sec: int, nanosec: int) -> float:
    return float(sec) + float(nanosec) * 1e-9


def is_zero_stamp(sec: int, nanosec: int) -> bool:
    return sec == 0 and nanosec == 0


__all__ = ["TrajectoryError", "TrajPoint", "Trajectory", "validate_trajectory", "TrajectoryFollower",
           "ArmController", "HandController", "GripperState", "STALL_GAP_M", "gripper_goal_problem",
           "time_from_msg", "is_zero_stamp"]
