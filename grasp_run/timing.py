"""Ruckig time parameterisation along a fixed joint path: a 1-DoF profile over the path parameter."""

from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig
from ruckig import Trajectory as RuckigTrajectory
from scipy.interpolate import CubicSpline

from grasp_run.params import ExecutorParams
from panda_description import ARM_JOINTS, ARM_LIMITS

SPLINE_SAMPLES_PER_KNOT = 8   # where the path's derivatives are bounded
TINY_S = 1e-9


@dataclass(frozen=True)
class Trajectory:
    """A timed arm trajectory (rest to rest) as it will be sent: what is planned is what runs."""

    times_s: np.ndarray            # (N,) from 0
    positions: np.ndarray          # (N, 7) rad
    velocities: np.ndarray         # (N, 7) rad/s
    accelerations: np.ndarray      # (N, 7) rad/s²
    joint_names: tuple[str, ...] = ARM_JOINTS

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    @property
    def start(self) -> np.ndarray:
        return self.positions[0]

    @property
    def end(self) -> np.ndarray:
        return self.positions[-1]


def scaled_limits(params: ExecutorParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (ARM_LIMITS.dq_max * params.velocity_scale,
            ARM_LIMITS.ddq_max * params.acceleration_scale,
            ARM_LIMITS.dddq_max * params.jerk_scale)


def profile_1dof(length: float, v: float, a: float, j: float) -> RuckigTrajectory:
    """Rest-to-rest jerk-limited profile for s: 0 -> length."""
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [float(length)]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [float(v)], [float(a)], [float(j)]
    traj = RuckigTrajectory(1)
    result = Ruckig(1).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise RuntimeError(f"Ruckig failed on a 1-DoF profile: {result}")
    return traj


def _sample_times(duration: float, dt: float) -> np.ndarray:
    """Sample instants, rounded to whole nanoseconds: what a ROS Duration can carry, so the
    trajectory sent is the trajectory planned, time stamps included."""
    n = max(1, int(np.ceil(duration / dt - 1e-9)))
    return np.round(np.linspace(0.0, duration, n + 1) * 1e9) / 1e9


def _segment(qa: np.ndarray, qb: np.ndarray, params: ExecutorParams) -> Trajectory:
    """Straight joint segment: dq/ds is constant, so the path limits are exact."""
    v, a, j = scaled_limits(params)
    length = float(np.linalg.norm(qb - qa))
    if length < TINY_S:
        z = np.zeros((1, 7))
        return Trajectory(np.zeros(1), qa[None].copy(), z, z.copy())
    u = (qb - qa) / length
    au = np.maximum(np.abs(u), TINY_S)
    prof = profile_1dof(length, (v / au).min(), (a / au).min(), (j / au).min())
    t = _sample_times(prof.duration, params.traj_dt_s)
    s, sd, sdd = (np.array(x).ravel() for x in zip(*(prof.at_time(ti) for ti in t)))
    pos = qa + np.outer(s, u)
    pos[0], pos[-1] = qa, qb
    return Trajectory(t, pos, np.outer(sd, u), np.outer(sdd, u))


def _concat(parts: list[Trajectory]) -> Trajectory:
    times, pos, vel, acc = [parts[0].times_s], [parts[0].positions], [parts[0].velocities], \
        [parts[0].accelerations]
    t0 = parts[0].duration_s
    for p in parts[1:]:  # drop each part's first sample: it equals the previous part's last
        times.append(p.times_s[1:] + t0)
        pos.append(p.positions[1:])
        vel.append(p.velocities[1:])
        acc.append(p.accelerations[1:])
        t0 += p.duration_s
    return Trajectory(np.concatenate(times), np.vstack(pos), np.vstack(vel), np.vstack(acc))


def time_joint_path(waypoints: np.ndarray, params: ExecutorParams) -> Trajectory:
    """Piecewise-straight joint path (OMPL's): rest at every corner so no corner is cut."""
    wp = np.asarray(waypoints, dtype=float)
    parts = [_segment(wp[i], wp[i + 1], params) for i in range(len(wp) - 1)]
    return _concat(parts) if parts else _segment(wp[0], wp[0], params)


def _spline_limits(cs: CubicSpline, s_knots: np.ndarray,
                   params: ExecutorParams) -> tuple[float, float, float]:
    """Path-parameter limits so q' s'' + q'' s'^2 etc. stay within every joint's limits."""
    v, a, j = scaled_limits(params)
    s = np.linspace(0, s_knots[-1], SPLINE_SAMPLES_PER_KNOT * len(s_knots))
    d1, d2, d3 = (np.maximum(np.abs(cs(s, k)).max(axis=0), TINY_S) for k in (1, 2, 3))
    # Velocity term alone, then half the acceleration budget to curvature (q'' s'^2).
    v_s = min((v / d1).min(), np.sqrt(a / (2 * d2)).min(), np.cbrt(j / (3 * d3)).min())
    a_s = (a / (2 * d1)).min()
    a_s = min(a_s, (j / (9 * d2 * v_s)).min())   # 3 q'' s' s'' within a third of the jerk
    j_s = (j / (3 * d1)).min()
    return float(v_s), float(a_s), float(j_s)


def time_smooth_path(waypoints: np.ndarray, params: ExecutorParams) -> Trajectory:
    """Densely sampled path (a Cartesian line's IK waypoints): one profile over the whole
    path through a cubic spline of the waypoints, so the line is never bent at a knot."""
    wp = np.asarray(waypoints, dtype=float)
    keep = np.r_[True, np.linalg.norm(np.diff(wp, axis=0), axis=1) > TINY_S]
    wp = wp[keep]
    if len(wp) < 3:
        return time_joint_path(wp, params)
    s_knots = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))]
    cs = CubicSpline(s_knots, wp, axis=0)
    prof = profile_1dof(s_knots[-1], *_spline_limits(cs, s_knots, params))
    t = _sample_times(prof.duration, params.traj_dt_s)
    s, sd, sdd = (np.array(x).ravel() for x in zip(*(prof.at_time(ti) for ti in t)))
    s = np.clip(s, 0.0, s_knots[-1])
    d1, d2 = cs(s, 1), cs(s, 2)
    pos = cs(s)
    pos[0], pos[-1] = wp[0], wp[-1]
    return Trajectory(t, pos, d1 * sd[:, None], d1 * sdd[:, None] + d2 * (sd**2)[:, None])


# A stop (cancel while moving) decelerates at up to this fraction of the datasheet
# acceleration: much firmer than planned motion (0.3), still inside what the arm accepts.
# At the planned speeds that stops it within 0.16 s.
STOP_ACCELERATION_FRACTION = 0.8
MIN_STOP_S = 0.05


def state_at(traj: Trajectory, t_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The planned position and velocity at t_s after the trajectory's start (linear
    between samples; held at the ends)."""
    t = float(np.clip(t_s, 0.0, traj.duration_s))
    q = np.array([np.interp(t, traj.times_s, traj.positions[:, i]) for i in range(7)])
    dq = np.array([np.interp(t, traj.times_s, traj.velocities[:, i]) for i in range(7)])
    if t >= traj.duration_s:
        dq[:] = 0.0
    return q, dq


def stopping_trajectory(q: np.ndarray, dq: np.ndarray) -> Trajectory:
    """One point, at rest, T [s] ahead: the arm's controller blends into it from its own
    commanded state, as a controller does with a trajectory whose first point is after 0.

    From (q, dq, zero acceleration) to (q_stop, 0, 0) in T a quintic blend with
    q_stop = q + dq T / 2 slows as dq (1 - 3s² + 2s³), never reversing, its largest
    deceleration 1.5 |dq| / T. T is the shortest keeping that within
    STOP_ACCELERATION_FRACTION of every joint's datasheet limit."""
    a = ARM_LIMITS.ddq_max * STOP_ACCELERATION_FRACTION
    duration = max(MIN_STOP_S, float((1.5 * np.abs(dq) / a).max()))
    duration = float(np.ceil(duration * 1e3) / 1e3)    # whole ms: what a Duration carries exactly
    q_stop = np.asarray(q, float) + np.asarray(dq, float) * duration / 2
    zero = np.zeros((1, 7))
    return Trajectory(np.array([duration]), q_stop[None], zero, zero.copy())
