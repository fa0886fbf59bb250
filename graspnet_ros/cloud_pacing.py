"""When a detector cycle that is due runs on the stored cloud, or waits for the next one."""

from __future__ import annotations

# A stored cloud at most this share of the camera's interval old is run at once: it is as
# fresh as the next one would be.
FRESH_SHARE = 0.25
# One older than this share of the interval is run too: the next cloud is late (the camera
# slowed or stopped), and a late grasp beats none.
LATE_SHARE = 1.5
# Cycles follow the camera's phase only while the rate that gives stays within this share
# of rate_hz: a rate the user set is kept before the clouds' freshness. Wide enough for a
# camera whose intervals jitter by a few % (the sim's, on a loaded machine), which the
# one interval the node measures carries.
RATE_TOLERANCE = 0.1


def locks_to_camera(period_s: float, interval_s: float | None) -> bool:
    """Whether cycles every period_s [s] can follow the phase of clouds every interval_s [s].

    Following the phase means each cycle runs on a cloud as it arrives, so cycles come a
    whole number of camera intervals apart: the lower multiple when its cloud is still
    fresh at the due time, else the upper one. That holds the rate only when the multiple
    is within RATE_TOLERANCE of the period: rate_hz 1 beside a 2 Hz camera (two intervals)
    or a 30 Hz one, not rate_hz 2 beside a 5 Hz camera (three intervals, 0.6 s: 1.67 Hz
    measured instead of 2). Unknown interval (before the second cloud): no."""
    if interval_s is None or interval_s <= 0.0:
        return False
    whole, rest = divmod(period_s, interval_s)
    multiple = whole if rest <= FRESH_SHARE * interval_s else whole + 1
    return multiple >= 1 and abs(multiple * interval_s - period_s) <= RATE_TOLERANCE * period_s


def run_stored_cloud(age_s: float, interval_s: float | None, period_s: float, late_s: float = 0.0) -> bool:
    """At a cycle's due time: run on the stored cloud, age_s old [s], now (True) or wait for
    the next one (False). interval_s: the last interval between two clouds' arrivals [s]
    (None before the second cloud: run). period_s: the cycles' period [s]; cycles that
    cannot follow the camera's phase (locks_to_camera) never wait. late_s: how long after
    its due time the cycle came to take a cloud [s] (the previous cycle overran its period).

    Why wait at all: clouds arrive at the camera's rate and the cycle at its own, so a cycle
    that takes whatever is stored runs on a cloud up to one camera interval old (0.5 s at
    the sim's 2 Hz), which adds that much to every grasp's latency. Waiting for the next
    cloud instead locks the cycles to the clouds' phase: the wait happens once, and later
    cycles find their cloud just arrived. A cycle already late (more than the fresh share of
    an interval) does not wait: its cycles take longer than its period, no phase can be
    kept, and waiting would lower the rate (at rate_hz 2 with 0.6 s cycles, to one cloud in
    two: 1 Hz instead of 1.6)."""
    if not locks_to_camera(period_s, interval_s):
        return True
    fresh = FRESH_SHARE * interval_s
    return age_s <= fresh or late_s > fresh or age_s >= LATE_SHARE * interval_s


def wait_before_running_s(age_s: float, interval_s: float | None, period_s: float,
                          late_s: float = 0.0) -> float:
    """How long a due cycle waits at most before its stored cloud, age_s old, counts as late
    and is run [s]; 0 when it runs now."""
    if run_stored_cloud(age_s, interval_s, period_s, late_s):
        return 0.0
    return LATE_SHARE * interval_s - age_s


def next_due_s(cloud_arrived_s: float, due_s: float, started_s: float, period_s: float,
               interval_s: float | None) -> float:
    """The next cycle's due time [s, monotonic], after a cycle due at due_s that started at
    started_s on a cloud that arrived at cloud_arrived_s: one period after that arrival
    when the cycles follow the camera's phase (locks_to_camera), else one period after
    due_s; one period after the start when that is already past (no catching up in a
    burst).

    Counting from the cloud's arrival locks the cycles to the camera's phase: at rate_hz 1
    beside a 2 Hz camera, the cloud of every second interval then arrives just as its cycle
    is due, instead of up to the fresh share of an interval earlier (measured beside the
    sim: clouds 0.12 s old when taken at the median, counting from the due time), and a
    camera clock that drifts against the wall clock is followed rather than slipped against.
    Where the phase cannot be followed, counting from the due time holds rate_hz. Before
    the second cloud (interval_s None) the first cloud's arrival sets the phase."""
    follow = interval_s is None or locks_to_camera(period_s, interval_s)
    start = cloud_arrived_s if follow else due_s
    nxt = start + period_s
    return nxt if nxt > started_s else started_s + period_s
