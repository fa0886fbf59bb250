"""builtin_interfaces Time/Duration <-> integer nanoseconds (exact, no float rounding)."""

from __future__ import annotations

from builtin_interfaces.msg import Duration, Time

NS_PER_S = 1_000_000_000


def ns_from_stamp(stamp) -> int:
    """builtin_interfaces/Time (or anything with sec/nanosec) -> integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def stamp_from_ns(t_ns: int) -> Time:
    return Time(sec=int(t_ns // NS_PER_S), nanosec=int(t_ns % NS_PER_S))


def duration_from_ns(t_ns: int) -> Duration:
    return Duration(sec=int(t_ns // NS_PER_S), nanosec=int(t_ns % NS_PER_S))


def seconds_from_duration(d) -> float:
    return int(d.sec) + int(d.nanosec) * 1e-9
