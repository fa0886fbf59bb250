"""A short, thread-safe history of joint states: the robot's configuration at a given stamp.

The detector and the executor get the camera pose of a cloud by forward kinematics of the
joint state *at the cloud's own stamp* (not "now": the arm may have moved since), which is
what robot_state_publisher + tf2 would give from the same inputs. The history keeps the last
`horizon_s` seconds (by stamp) of 9-vectors in `ALL_JOINTS` order and answers a lookup with
the configuration at a stamp, or with how far the nearest sample is when none is close
enough.

Lookup rule: an exact stamp returns that sample; a stamp between two samples that are both
within `tolerance_s` of it is linearly interpolated; otherwise the nearest sample within
`tolerance_s` is returned; otherwise the lookup fails with `gap_s` = distance to the
nearest sample (inf when the history is empty). Stamps are integer nanoseconds.
"""

from __future__ import annotations

import bisect
import math
import threading
from dataclasses import dataclass

import numpy as np

from panda_description import ALL_JOINTS, ARM_JOINTS, FINGER_JOINTS, FINGER_MAX_M
from ros_common.stamps import ns_from_stamp


@dataclass(frozen=True)
class JointLookup:
    """q: 9 positions in ALL_JOINTS order (None when not found); gap_s: nearest sample's
    distance from the stamp [s]; newest_ns, oldest_ns: the newest and oldest stamps held
    (None when empty); stamp_ns: the stamp looked up."""

    q: np.ndarray | None
    gap_s: float
    newest_ns: int | None
    oldest_ns: int | None = None
    stamp_ns: int | None = None

    @property
    def ok(self) -> bool:
        return self.q is not None

    def describe(self) -> str:
        """Where the stamp lies against the history, for a failed lookup's message: a stamp
        outside the history is `gap_s` from its nearest edge, which is not how old it is
        (a cloud 10 s old against a 5 s history is ~5 s before the oldest sample)."""
        if self.newest_ns is None or self.oldest_ns is None:
            return "no joint state received"
        span = (f"the history holds {self.oldest_ns * 1e-9:.3f}..{self.newest_ns * 1e-9:.3f} s "
                f"({(self.newest_ns - self.oldest_ns) * 1e-9:.3f} s)")
        if self.stamp_ns is None:
            return f"nearest joint state {self.gap_s:.3f} s away; {span}"
        t = self.stamp_ns
        if t < self.oldest_ns:
            where = (f"{(self.oldest_ns - t) * 1e-9:.3f} s before the oldest joint state kept "
                     f"and {(self.newest_ns - t) * 1e-9:.3f} s before the newest")
        elif t > self.newest_ns:
            where = f"{(t - self.newest_ns) * 1e-9:.3f} s after the newest joint state"
        else:
            where = f"inside the history, {self.gap_s:.3f} s from the nearest joint state"
        return f"stamp {t * 1e-9:.3f} s is {where}; {span}"


@dataclass(frozen=True)
class JointSample:
    """One joint state: stamp [ns], the 7 arm joints [rad] and the 2 finger joints [m]."""

    stamp_ns: int
    q: np.ndarray
    fingers: np.ndarray


class JointHistory:
    """Joint states keyed by stamp; add() from a subscription, lookup() from anywhere."""

    def __init__(self, horizon_s: float = 5.0, max_samples: int = 2000):
        self.horizon_ns = int(horizon_s * 1e9)
        self.max_samples = int(max_samples)
        self._stamps: list[int] = []
        self._qs: list[np.ndarray] = []
        self._last_fingers = np.full(len(FINGER_JOINTS), FINGER_MAX_M)
        self._cond = threading.Condition()

    def __len__(self) -> int:
        with self._cond:
            return len(self._stamps)

    def add(self, names, positions, stamp_ns: int) -> bool:
        """Stores one joint state; False (ignored) when an arm joint is missing.

        Names may come in any order and may include joints of other robots. Finger joints
        that are absent keep their last known value (they do not move the camera).
        """
        index = {n: i for i, n in enumerate(names)}
        if any(j not in index for j in ARM_JOINTS) or len(positions) < len(names):
            return False
        q = np.empty(len(ALL_JOINTS))
        for k, j in enumerate(ARM_JOINTS):
            q[k] = positions[index[j]]
        stamp_ns = int(stamp_ns)
        with self._cond:
            fingers = self._last_fingers.copy()
            for k, j in enumerate(FINGER_JOINTS):
                if j in index:
                    fingers[k] = positions[index[j]]
            q[len(ARM_JOINTS):] = fingers
            if not np.all(np.isfinite(q)):
                return False
            self._last_fingers = fingers
            if self._stamps and stamp_ns < self._stamps[-1] - self.horizon_ns:
                # Time went backwards by more than the horizon (sim reset, bag loop):
                # the old samples describe another timeline.
                self._stamps.clear()
                self._qs.clear()
            i = bisect.bisect_left(self._stamps, stamp_ns)
            if i < len(self._stamps) and self._stamps[i] == stamp_ns:
                self._qs[i] = q
            else:
                self._stamps.insert(i, stamp_ns)
                self._qs.insert(i, q)
            cutoff = self._stamps[-1] - self.horizon_ns
            drop = bisect.bisect_left(self._stamps, cutoff)
            drop = max(drop, len(self._stamps) - self.max_samples)
            if drop > 0:
                del self._stamps[:drop]
                del self._qs[:drop]
            self._cond.notify_all()
        return True

    def add_msg(self, msg) -> bool:
        """add() for a sensor_msgs/JointState."""
        return self.add(list(msg.name), list(msg.position), ns_from_stamp(msg.header.stamp))

    def latest(self) -> JointSample | None:
        """The newest joint state held (None when empty)."""
        with self._cond:
            if not self._stamps:
                return None
            q = self._qs[-1]
            n = len(ARM_JOINTS)
            return JointSample(self._stamps[-1], q[:n].copy(), q[n:].copy())

    def newest_ns(self) -> int | None:
        with self._cond:
            return self._stamps[-1] if self._stamps else None

    def lookup(self, stamp_ns: int, tolerance_s: float) -> JointLookup:
        """The configuration at stamp_ns (see the module docstring for the rule)."""
        with self._cond:
            return self._lookup(int(stamp_ns), int(tolerance_s * 1e9))

    def wait_lookup(self, stamp_ns: int, tolerance_s: float, timeout_s: float) -> JointLookup:
        """lookup(), but when the history has not yet reached stamp_ns + tolerance (joint
        states and clouds travel on different topics), waits up to timeout_s for it."""
        stamp_ns, tol_ns = int(stamp_ns), int(tolerance_s * 1e9)
        with self._cond:
            def settled() -> bool:
                if not self._stamps or self._stamps[-1] < stamp_ns:
                    return False
                return self._lookup(stamp_ns, tol_ns).ok or self._stamps[-1] >= stamp_ns + tol_ns
            self._cond.wait_for(settled, timeout=max(0.0, timeout_s))
            return self._lookup(stamp_ns, tol_ns)

    def _lookup(self, stamp_ns: int, tol_ns: int) -> JointLookup:
        stamps = self._stamps
        if not stamps:
            return JointLookup(None, math.inf, None, None, stamp_ns)
        newest, oldest = stamps[-1], stamps[0]
        i = bisect.bisect_left(stamps, stamp_ns)
        if i < len(stamps) and stamps[i] == stamp_ns:
            return JointLookup(self._qs[i].copy(), 0.0, newest, oldest, stamp_ns)
        before = i - 1 if i > 0 else None
        after = i if i < len(stamps) else None
        gaps = {k: abs(stamps[k] - stamp_ns) for k in (before, after) if k is not None}
        nearest = min(gaps, key=gaps.get)
        gap_ns = gaps[nearest]
        if gap_ns > tol_ns:
            return JointLookup(None, gap_ns * 1e-9, newest, oldest, stamp_ns)
        if before is not None and after is not None and max(gaps.values()) <= tol_ns:
            a = (stamp_ns - stamps[before]) / (stamps[after] - stamps[before])
            q = (1.0 - a) * self._qs[before] + a * self._qs[after]
            return JointLookup(q, gap_ns * 1e-9, newest, oldest, stamp_ns)
        return JointLookup(self._qs[nearest].copy(), gap_ns * 1e-9, newest, oldest, stamp_ns)
