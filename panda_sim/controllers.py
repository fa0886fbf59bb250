"""Trajectory validation, time interpolation and the arm/hand controller logic (no ROS, no pybullet)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from panda_description import ARM_JOINTS, ARM_LIMITS, FINGER_EFFORT_MAX_N, FINGER_JOINTS, FINGER_MAX_M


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
        self.efforts = traj.efforts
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

    def segment_end(self, t: float) -> int:
        """Index (into the received points) of the point the motion is heading to at t."""
        tau = t - self.t_start
        k = int(np.searchsorted(self.times, tau, side="right"))
        k = min(k, len(self.times) - 1)
        offset = len(self.times) - (len(self.efforts) if self.efforts is not None else len(self.times))
        return max(k - offset, 0)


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


class HandController:
    """Finger targets (m each, 0..0.04) and the grip force limit [N].

    The force of a point is the largest effort it gives; effort <= 0 or absent means
    default_force_n. Forces are clipped to the URDF's 20 N per finger. A trajectory naming
    one finger moves both (the real hand is one mechanism; pybullet ignores the mimic).
    """

    def __init__(self, default_force_n: float = FINGER_EFFORT_MAX_N, open_m: float = FINGER_MAX_M):
        self.default_force_n = float(default_force_n)
        self.follower: TrajectoryFollower | None = None
        self.target = np.array([open_m, open_m])
        self.force_n = self.default_force_n

    def _force(self, efforts_row) -> float:
        f = float(np.max(efforts_row)) if efforts_row is not None and len(efforts_row) else 0.0
        f = self.default_force_n if f <= 0 else f
        return float(min(f, FINGER_EFFORT_MAX_N))

    def reset(self, open_m: float = FINGER_MAX_M):
        self.follower = None
        self.target = np.array([open_m, open_m])
        self.force_n = self.default_force_n

    def start(self, traj: Trajectory, cmd_idx: list[int], t_start: float, q_now):
        if len(cmd_idx) == 1:  # mirror the one named finger to both
            traj = Trajectory(traj.times, np.repeat(traj.positions, 2, axis=1),
                              None if traj.velocities is None else np.repeat(traj.velocities, 2, axis=1),
                              None if traj.accelerations is None else np.repeat(traj.accelerations, 2, axis=1),
                              traj.efforts)
        self.follower = TrajectoryFollower(traj, t_start, q_now)

    def command(self, t: float) -> tuple[np.ndarray, float]:
        """Finger targets (2,) [m] and the force limit [N] at sim time t [s]."""
        if self.follower is not None:
            q, _ = self.follower.sample(t)
            eff = self.follower.efforts
            self.force_n = self._force(None if eff is None else eff[self.follower.segment_end(t)])
            self.target = np.clip(q, 0.0, FINGER_MAX_M)
            if self.follower.done(t):
                self.follower = None
        return self.target.copy(), self.force_n


def finger_limits() -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(len(FINGER_JOINTS)), np.full(len(FINGER_JOINTS), FINGER_MAX_M)


def time_from_msg(sec: int, nanosec: int) -> float:
    return float(sec) + float(nanosec) * 1e-9


def is_zero_stamp(sec: int, nanosec: int) -> bool:
    return sec == 0 and nanosec == 0


__all__ = ["TrajectoryError", "TrajPoint", "Trajectory", "validate_trajectory", "TrajectoryFollower",
           "ArmController", "HandController", "finger_limits", "time_from_msg", "is_zero_stamp"]
