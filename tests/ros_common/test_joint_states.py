"""Joint-state history: q at a stamp, interpolation, gaps, ordering, horizon. No ROS graph."""

import math
import threading
import time

import numpy as np

from panda_description import ALL_JOINTS, ARM_JOINTS
from ros_common.joint_states import JointHistory
from ros_common.stamps import ns_from_stamp

S = 1_000_000_000


def q_at(t: float) -> list[float]:
    return [t + k for k in range(9)]


def filled(stamps_s, horizon_s=5.0) -> JointHistory:
    h = JointHistory(horizon_s=horizon_s)
    for t in stamps_s:
        assert h.add(list(ALL_JOINTS), q_at(t), int(t * S))
    return h


def test_exact_interpolated_nearest_and_gap():
    h = filled([10.00, 10.02, 10.04])
    exact = h.lookup(int(10.02 * S), 0.01)
    assert exact.ok and exact.gap_s == 0.0
    np.testing.assert_allclose(exact.q, q_at(10.02))
    mid = h.lookup(int(10.03 * S), 0.015)
    assert mid.ok and math.isclose(mid.gap_s, 0.01, abs_tol=1e-9)
    np.testing.assert_allclose(mid.q, q_at(10.03), atol=1e-9)
    after = h.lookup(int(10.06 * S), 0.03)        # past the newest: nearest sample
    np.testing.assert_allclose(after.q, q_at(10.04))
    miss = h.lookup(int(10.50 * S), 0.05)
    assert not miss.ok and math.isclose(miss.gap_s, 0.46, abs_tol=1e-9)
    assert miss.newest_ns == int(10.04 * S)
    assert not JointHistory().lookup(0, 1.0).ok and JointHistory().lookup(0, 1.0).gap_s == math.inf


def test_names_in_any_order_and_missing_fingers():
    h = JointHistory()
    names = list(reversed(ARM_JOINTS)) + ["some_other_joint"]
    pos = list(reversed(range(7))) + [99.0]
    assert h.add(names, pos, 5 * S)
    got = h.lookup(5 * S, 0.01).q
    np.testing.assert_allclose(got[:7], range(7))
    np.testing.assert_allclose(got[7:], [0.04, 0.04])     # fingers default to open
    assert not h.add(list(ARM_JOINTS[:6]), list(range(6)), 6 * S)   # an arm joint missing
    assert not h.add(list(ALL_JOINTS), [float("nan")] * 9, 6 * S)


def test_out_of_order_horizon_and_time_reset():
    h = filled([1.0, 3.0, 2.0], horizon_s=5.0)
    np.testing.assert_allclose(h.lookup(2 * S, 0.001).q, q_at(2.0))
    h.add(list(ALL_JOINTS), q_at(7.5), int(7.5 * S))          # 1.0 and 2.0 fall out
    assert len(h) == 2 and not h.lookup(1 * S, 0.1).ok
    h.add(list(ALL_JOINTS), q_at(0.5), int(0.5 * S))          # sim reset: back in time
    assert len(h) == 1 and h.lookup(int(0.5 * S), 0.0).ok


def test_wait_lookup_returns_when_the_stamp_arrives():
    h = filled([1.0])
    def later():
        time.sleep(0.1)
        h.add(list(ALL_JOINTS), q_at(1.2), int(1.2 * S))
    threading.Thread(target=later).start()
    t0 = time.monotonic()
    got = h.wait_lookup(int(1.2 * S), 0.01, timeout_s=5.0)
    assert got.ok and time.monotonic() - t0 < 2.0
    t0 = time.monotonic()
    assert not h.wait_lookup(int(9 * S), 0.01, timeout_s=0.2).ok
    assert 0.15 < time.monotonic() - t0 < 2.0


def test_ns_from_stamp():
    from builtin_interfaces.msg import Time
    assert ns_from_stamp(Time(sec=3, nanosec=5)) == 3 * S + 5


def test_a_miss_tells_the_stamps_distance_from_the_history_not_just_from_its_edge():
    # 5 s of history at 100 Hz ending at t = 100 s; a cloud stamped 10 s before the newest
    h = filled([95.0 + k * 0.01 for k in range(501)], horizon_s=5.0)
    miss = h.lookup(90 * S, 0.05)
    assert not miss.ok and math.isclose(miss.gap_s, 5.0, abs_tol=1e-6)   # to the oldest kept
    assert (miss.oldest_ns, miss.newest_ns, miss.stamp_ns) == (95 * S, 100 * S, 90 * S)
    text = miss.describe()
    assert "stamp 90.000 s is 5.000 s before the oldest joint state kept" in text, text
    assert "10.000 s before the newest" in text, text
    assert "the history holds 95.000..100.000 s (5.000 s)" in text, text
    ahead = h.lookup(int(100.5 * S), 0.05)
    assert "0.500 s after the newest joint state" in ahead.describe(), ahead.describe()
    assert JointHistory().lookup(0, 1.0).describe() == "no joint state received"
