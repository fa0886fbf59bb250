"""A tf2-style transform tree (tf2 BufferCore, reduced) in numpy/scipy, because there is no tf2_ros wheel here."""

from __future__ import annotations

import bisect
import difflib
import math
import operator
import threading
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ros_common.transforms import invert_transform

NS_PER_S = 1_000_000_000
_RIGID_ATOL = 1e-6
_MIN_QUAT_NORM = 1e-9
_EYE3 = np.eye(3)


class TransformError(LookupError):
    """A lookup the buffer cannot answer; the message names the frame, link or stamp at fault."""


class UnknownFrameError(TransformError):
    def __init__(self, frame: str, known: set[str], context: str = "") -> None:
        self.frame = frame
        hint = difflib.get_close_matches(frame, sorted(known), n=1)
        tail = f"did you mean {hint[0]!r}?" if hint else f"{len(known)} frames known"
        super().__init__(f"{context}frame {frame!r} is unknown ({tail})")


class NotConnectedError(TransformError):
    def __init__(self, target: str, source: str, target_root: str, source_root: str) -> None:
        self.target, self.source = target, source
        super().__init__(f"cannot transform {source!r} into {target!r}: the frames are in different trees "
                         f"(rooted at {source_root!r} and {target_root!r})")


class ExtrapolationError(TransformError):
    def __init__(self, query: _Query, parent: str, child: str, nearest_ns: int) -> None:
        self.target, self.source, self.stamp_ns = query.target, query.source, query.stamp_ns
        self.parent, self.child, self.nearest_ns = parent, child, nearest_ns
        self.future = query.stamp_ns > nearest_ns
        self.gap_ns = abs(query.stamp_ns - nearest_ns)
        when = ("latest common time " if query.latest else "") + f"t={format_stamp(query.stamp_ns)}"
        side, end = ("future", "newest") if self.future else ("past", "oldest")
        super().__init__(
            f"cannot transform {query.source!r} into {query.target!r} at {when}: link {parent!r} -> {child!r} "
            f"would extrapolate {self.gap_ns / 1e6:.3f} ms into the {side} "
            f"({end} sample t={format_stamp(nearest_ns)}, tolerance {query.tolerance_ns / 1e6:g} ms)")


def format_stamp(stamp_ns: int) -> str:
    """Integer nanoseconds as exact seconds ("12.500000000 s"): floats lose digits at wall-clock stamps."""
    return f"{stamp_ns // NS_PER_S}.{stamp_ns % NS_PER_S:09d} s"


def _vector(values, n: int, what: str, frame: str) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (n,):
        raise ValueError(f"{what} of frame {frame!r} must hold {n} numbers, got shape {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"{what} of frame {frame!r} is not finite: {v.tolist()}")
    return v


def _matrix(t: tuple[float, ...], q: tuple[float, ...]) -> np.ndarray:
    # Plain floats: a dozen products beat scipy's per-call overhead on a hot lookup path.
    x, y, z, w = q
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w), t[0]],
        [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w), t[1]],
        [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y), t[2]],
        [0.0, 0.0, 0.0, 1.0],
    ])


def matrix_from_tq(translation, quaternion_xyzw, frame: str = "?") -> np.ndarray:
    """4x4 from a translation (3,) and a quaternion (x, y, z, w), geometry_msgs/Transform's layout.

    The quaternion is normalised; a zero or non-finite one, or a non-finite translation, raises
    ValueError naming `frame`."""
    t = _vector(translation, 3, "translation", frame)
    q = _vector(quaternion_xyzw, 4, "quaternion", frame)
    norm = float(np.linalg.norm(q))
    if norm < _MIN_QUAT_NORM:
        raise ValueError(f"quaternion of frame {frame!r} is zero: {q.tolist()}")
    return _matrix(tuple(t.tolist()), tuple((q / norm).tolist()))


def tq_from_matrix(transform, frame: str = "?") -> tuple[np.ndarray, np.ndarray]:
    """(translation (3,), unit quaternion (x, y, z, w) with w >= 0) of a 4x4 rigid transform."""
    T = _rigid(transform, f"of frame {frame!r}")
    return T[:3, 3].copy(), Rotation.from_matrix(T[:3, :3]).as_quat(canonical=True)


def _rigid(transform, what: str) -> np.ndarray:
    T = np.array(transform, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"transform {what} must be 4x4, got shape {T.shape}")
    if not np.isfinite(T).all():
        raise ValueError(f"transform {what} is not finite")
    R = T[:3, :3]
    # Orthonormal and det > 0 (a reflection passes R^T R = I); plain float checks keep a set cheap.
    if (T[3].tolist() != [0.0, 0.0, 0.0, 1.0] or float(np.abs(R.T @ R - _EYE3).max()) > _RIGID_ATOL
            or float(np.dot(np.cross(R[:, 0], R[:, 1]), R[:, 2])) <= 0.0):
        raise ValueError(f"transform {what} is not rigid (rotation not orthonormal, or last row not 0 0 0 1)")
    return T


def _stamp(stamp_ns: int) -> int:
    if isinstance(stamp_ns, bool):
        raise TypeError("stamp_ns must be an integer count of nanoseconds, not a bool")
    s = operator.index(stamp_ns)  # refuses floats: a float stamp has already lost nanoseconds
    if s < 0:
        raise ValueError(f"stamp_ns must be >= 0, got {s}")
    return s


def _duration_ns(seconds: float, name: str) -> int:
    if not (math.isfinite(seconds) and seconds >= 0.0):
        raise ValueError(f"{name} must be finite and >= 0, got {seconds}")
    return round(seconds * NS_PER_S)


@dataclass(frozen=True, slots=True)
class _Sample:
    stamp_ns: int
    matrix: np.ndarray  # read-only; lookups hand out copies
    translation: tuple[float, float, float]
    quat: tuple[float, float, float, float]


def _sample(transform, stamp_ns: int, parent: str, child: str) -> _Sample:
    T = _rigid(transform, f"{parent!r} -> {child!r}")
    T.flags.writeable = False
    rows = T.tolist()
    return _Sample(stamp_ns, T, (rows[0][3], rows[1][3], rows[2][3]), _quat_of(rows))


def _sample_tq(translation, quaternion_xyzw, stamp_ns: int, frame: str) -> _Sample:
    """A sample straight from geometry_msgs/Transform's fields: a matrix built from a unit
    quaternion is rigid by construction, so none of _rigid's checks, nor the way back to a
    quaternion, is needed. Plain floats: numpy on 3- and 4-vectors cost the detector a tenth
    of a core at the sim's /tf rate."""
    t, q = _floats(translation, 3, "translation", frame), _floats(quaternion_xyzw, 4, "quaternion", frame)
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if norm < _MIN_QUAT_NORM:
        raise ValueError(f"quaternion of frame {frame!r} is zero: {list(q)}")
    q = (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)
    T = _matrix(t, q)
    T.flags.writeable = False
    return _Sample(stamp_ns, T, t, q)


def _floats(values, n: int, what: str, frame: str) -> tuple[float, ...]:
    """n finite floats; anything else raises _vector's ValueError."""
    try:
        v = tuple(float(x) for x in values)
    except (TypeError, ValueError):
        v = ()
    if len(v) == n and all(math.isfinite(x) for x in v):
        return v
    return tuple(_vector(values, n, what, frame).tolist())   # raises, naming the fault


def _quat_of(m: list[list[float]]) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a rotation matrix, by Shepperd's branch on the largest term.

    Plain floats: scipy's Rotation.from_matrix costs ~100 us a call, too much at /tf rates."""
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = ((m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, 0.25 * s)
    elif m[0][0] >= m[1][1] and m[0][0] >= m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2])
        q = (0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s, (m[2][1] - m[1][2]) / s)
    elif m[1][1] >= m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2])
        q = ((m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s, (m[0][2] - m[2][0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1])
        q = ((m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s, (m[1][0] - m[0][1]) / s)
    n = math.sqrt(sum(c * c for c in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _slerp(q0: tuple[float, ...], q1: tuple[float, ...], r: float) -> tuple[float, ...]:
    if sum(a * b for a, b in zip(q0, q1)) < 0.0:
        q1 = tuple(-b for b in q1)  # q and -q are one rotation: take the short way round
    # Half the angle between the unit quaternions, by atan2: acos(dot) is inaccurate near 0.
    diff = math.sqrt(sum((b - a) ** 2 for a, b in zip(q0, q1)))
    summ = math.sqrt(sum((b + a) ** 2 for a, b in zip(q0, q1)))
    theta = 2.0 * math.atan2(diff, summ)
    s = math.sin(theta)
    if s < 1e-9:
        w0, w1 = 1.0 - r, r  # equal rotations: lerp is exact to far below float precision
    else:
        w0, w1 = math.sin((1.0 - r) * theta) / s, math.sin(r * theta) / s
    q = [w0 * a + w1 * b for a, b in zip(q0, q1)]
    n = math.sqrt(sum(c * c for c in q))
    return tuple(c / n for c in q)


def _interpolate(a: _Sample, b: _Sample, r: float) -> np.ndarray:
    t = tuple(x + r * (y - x) for x, y in zip(a.translation, b.translation))
    return _matrix(t, _slerp(a.quat, b.quat, r))


@dataclass(slots=True)
class _Link:
    parent: str
    static: bool
    stamps: list[int] = field(default_factory=list)
    samples: list[_Sample] = field(default_factory=list)


@dataclass(frozen=True, slots=True)
class _Query:
    target: str
    source: str
    stamp_ns: int
    latest: bool
    tolerance_ns: int


class TfBuffer:
    """Transform tree with static and time-stamped dynamic links, as tf2's BufferCore.

    `TfBuffer` stores links `parent -> child` as 4x4 float64 rigid transforms (the pose of the
    child in the parent) stamped in integer nanoseconds, and answers `lookup(target, source,
    stamp_ns)` with T_target_source (maps points in `source` into `target`) by walking both
    frames up to their common ancestor.

    Rules, as in tf2 unless noted:
    - Each child has one parent. A child's link is static (valid at every time; the latest
      `set_transform` call wins, whatever its stamp) or dynamic (a time-sorted history).
      Setting a child under another parent, or with the other kind, replaces its link and
      history. A link that would close a loop is refused.
    - Dynamic history keeps the samples no older than `cache_s` before the newest, and at most
      `max_samples`. A stamp older than that window (time went back: sim reset, bag loop)
      clears the child's history first, rather than being dropped as late data.
    - Between two samples a link is interpolated: translation linearly, rotation by slerp. An
      exact stamp returns its sample bit for bit. Outside the history nothing is extrapolated;
      a stamp within `tolerance_s` (default 0) of the oldest/newest sample returns that sample.
    - `stamp_ns = 0` asks for the latest common time: the smallest of the newest stamps of the
      chain's dynamic links (each link covers it, unless some link's history starts after it,
      which then fails as a lookup into the past). A chain of static links only needs no time.
      So a sample stamped exactly 0 ns is only returned when it is the latest one.
    - Failures raise `TransformError` (a `LookupError`): `UnknownFrameError`,
      `NotConnectedError` or `ExtrapolationError`, each message naming what to blame.

    Every public method takes one lock, so a subscription thread may `set_transform` while
    another thread calls `lookup`. Only numpy, scipy and the standard library are imported.
    """

    def __init__(self, cache_s: float = 10.0, max_samples: int = 10_000) -> None:
        self._cache_ns = _duration_ns(cache_s, "cache_s")
        if self._cache_ns <= 0 or max_samples < 1:
            raise ValueError(f"need cache_s > 0 and max_samples >= 1, got {cache_s}, {max_samples}")
        self._max_samples = int(max_samples)
        self._links: dict[str, _Link] = {}
        self._child_count: Counter[str] = Counter()  # parents -> children: makes `known` O(1)
        self._lock = threading.Lock()

    # -- writing --------------------------------------------------------------------------

    def set_transform(self, parent: str, child: str, transform, stamp_ns: int, static: bool = False) -> None:
        """Store the 4x4 pose of `child` in `parent` at `stamp_ns` (static: at every time)."""
        self._store(parent, child, lambda stamp: _sample(transform, stamp, parent, child), stamp_ns, static)

    def set_transform_tq(self, parent: str, child: str, translation, quaternion_xyzw, stamp_ns: int,
                         static: bool = False) -> None:
        """`set_transform` from geometry_msgs/Transform's translation (3,) and quaternion (x, y, z, w)."""
        self._store(parent, child, lambda stamp: _sample_tq(translation, quaternion_xyzw, stamp, child),
                    stamp_ns, static)

    def _store(self, parent: str, child: str, make_sample, stamp_ns: int, static: bool) -> None:
        if not parent or not child or parent == child:
            raise ValueError(f"a link needs two different non-empty frames, got {parent!r} -> {child!r}")
        sample = make_sample(_stamp(stamp_ns))
        with self._lock:
            self._check_no_loop(parent, child)
            link = self._links.get(child)
            if link is None or link.parent != parent or link.static != static:
                link = self._replace_link(child, parent, static)
            if static:
                link.stamps, link.samples = [sample.stamp_ns], [sample]
            else:
                self._insert(link, sample)

    def clear(self) -> None:
        with self._lock:
            self._links.clear()
            self._child_count.clear()

    def _check_no_loop(self, parent: str, child: str) -> None:
        frame: str | None = parent
        while frame is not None:
            if frame == child:
                raise ValueError(f"link {parent!r} -> {child!r} would close a loop: {parent!r} is below {child!r}")
            link = self._links.get(frame)
            frame = link.parent if link else None

    def _replace_link(self, child: str, parent: str, static: bool) -> _Link:
        old = self._links.get(child)
        if old is not None:
            self._child_count[old.parent] -= 1
            if not self._child_count[old.parent]:
                del self._child_count[old.parent]
        self._child_count[parent] += 1
        link = self._links[child] = _Link(parent, static)
        return link

    def _insert(self, link: _Link, sample: _Sample) -> None:
        stamps, samples, t = link.stamps, link.samples, sample.stamp_ns
        if stamps and t < stamps[-1] - self._cache_ns:
            # Time went back (sim reset, bag loop): the old samples would sit in the new run's future.
            stamps.clear()
            samples.clear()
        i = bisect.bisect_left(stamps, t)
        if i < len(stamps) and stamps[i] == t:
            samples[i] = sample
        else:
            stamps.insert(i, t)
            samples.insert(i, sample)
        cut = max(bisect.bisect_left(stamps, stamps[-1] - self._cache_ns), len(stamps) - self._max_samples)
        if cut > 0:
            del stamps[:cut]
            del samples[:cut]

    # -- reading --------------------------------------------------------------------------

    def lookup(self, target_frame: str, source_frame: str, stamp_ns: int, tolerance_s: float = 0.0) -> np.ndarray:
        """T_target_source (4x4 float64, a fresh array) at `stamp_ns`; 0 = latest common time."""
        stamp, tol = _stamp(stamp_ns), _duration_ns(tolerance_s, "tolerance_s")
        with self._lock:
            return self._lookup(target_frame, source_frame, stamp, tol)

    def can_transform(self, target_frame: str, source_frame: str, stamp_ns: int, tolerance_s: float = 0.0) -> bool:
        try:
            self.lookup(target_frame, source_frame, stamp_ns, tolerance_s)
        except TransformError:
            return False
        return True

    def frames(self) -> set[str]:
        with self._lock:
            return set(self._links) | set(self._child_count)

    def parent_of(self, child: str) -> str | None:
        """The parent frame of `child`, None for a root; UnknownFrameError for a frame never seen."""
        with self._lock:
            link = self._links.get(child)
            if link is None and child not in self._child_count:
                raise UnknownFrameError(child, set(self._links) | set(self._child_count))
            return link.parent if link else None

    def static_frames(self) -> set[str]:
        """Child frames whose link to their parent is static."""
        with self._lock:
            return {c for c, link in self._links.items() if link.static}

    def dynamic_frames(self) -> set[str]:
        """Child frames whose link to their parent is a time-stamped history."""
        with self._lock:
            return {c for c, link in self._links.items() if not link.static}

    def history(self, child: str) -> tuple[int, ...]:
        """Stamps held for `child`'s link, oldest first (one for a static link, none for a root)."""
        with self._lock:
            link = self._links.get(child)
            return tuple(link.stamps) if link else ()

    def _known(self, frame: str) -> bool:
        return frame in self._links or frame in self._child_count

    def _up(self, frame: str) -> list[str]:
        chain = [frame]
        while (link := self._links.get(chain[-1])) is not None:
            chain.append(link.parent)
        return chain

    def _lookup(self, target: str, source: str, stamp: int, tol: int) -> np.ndarray:
        for frame in (target, source):
            if not self._known(frame):
                known = set(self._links) | set(self._child_count)
                raise UnknownFrameError(frame, known, f"cannot transform {source!r} into {target!r}: ")
        if target == source:
            return np.eye(4)
        up_source, up_target = self._up(source), self._up(target)
        depth = {f: i for i, f in enumerate(up_source)}
        k = next((j for j, f in enumerate(up_target) if f in depth), None)
        if k is None:
            raise NotConnectedError(target, source, up_target[-1], up_source[-1])
        source_side, target_side = up_source[:depth[up_target[k]]], up_target[:k]
        latest = stamp == 0
        if latest:
            stamp = self._latest_common(source_side + target_side)
        query = _Query(target, source, stamp, latest, tol)
        T_common_source = self._chain(source_side, query)
        T_common_target = self._chain(target_side, query)
        if T_common_target is None:
            return T_common_source
        T_target_common = invert_transform(T_common_target)
        return T_target_common if T_common_source is None else T_target_common @ T_common_source

    def _latest_common(self, children: list[str]) -> int:
        newest = [link.stamps[-1] for c in children if not (link := self._links[c]).static]
        return min(newest) if newest else 0

    def _chain(self, children: list[str], query: _Query) -> np.ndarray | None:
        """T_top_first over the links of `children` (listed upwards); None for an empty chain."""
        acc = None
        for child in children:
            T = self._at(child, query)
            acc = T.copy() if acc is None else T @ acc
        return acc

    def _at(self, child: str, query: _Query) -> np.ndarray:
        link = self._links[child]
        samples = link.samples
        if link.static:
            return samples[0].matrix
        stamps, t = link.stamps, query.stamp_ns
        i = bisect.bisect_left(stamps, t)
        if i < len(stamps) and stamps[i] == t:
            return samples[i].matrix
        if i == 0 or i == len(stamps):
            edge = samples[0] if i == 0 else samples[-1]
            if abs(t - edge.stamp_ns) <= query.tolerance_ns:
                return edge.matrix
            raise ExtrapolationError(query, link.parent, child, edge.stamp_ns)
        a, b = samples[i - 1], samples[i]
        return _interpolate(a, b, (t - a.stamp_ns) / (b.stamp_ns - a.stamp_ns))
