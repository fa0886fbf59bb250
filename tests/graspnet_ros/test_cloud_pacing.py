"""The detector's cycle pacing (graspnet_ros.cloud_pacing) against a simulated camera."""

import numpy as np
import pytest

from graspnet_ros.cloud_pacing import locks_to_camera, next_due_s, run_stored_cloud, wait_before_running_s


def run_cycles(cloud_times: np.ndarray, period_s: float, cycle_s: float, end_s: float):
    """Event simulation of the node's loop: (start time, age of the cloud run) per cycle."""
    runs, due, t, last_run, late = [], 0.0, 0.0, -np.inf, None
    while True:
        t = max(t, due)
        if late is None:            # the loop comes to take a cloud: how late it is
            late = t - due
        arrived = cloud_times[cloud_times <= t]
        if not len(arrived) or arrived[-1] <= last_run:    # nothing stored: the next cloud
            upcoming = cloud_times[cloud_times > t]
            if not len(upcoming) or upcoming[0] > end_s:
                return runs
            t = upcoming[0]
            continue
        interval = float(np.diff(arrived)[-1]) if len(arrived) > 1 else None
        wait = wait_before_running_s(t - arrived[-1], interval, period_s, late)
        upcoming = cloud_times[cloud_times > t]
        if wait > 0.0:      # woken by the next cloud or by lateness, whichever is first
            t = min(t + wait, upcoming[0]) if len(upcoming) else t + wait
            continue
        if t > end_s:
            return runs
        runs.append((t, t - arrived[-1]))
        last_run, late = arrived[-1], None
        due = next_due_s(arrived[-1], due, t, period_s, interval)
        t += cycle_s


@pytest.mark.parametrize("camera_hz, phase_s", [(2.0, 0.3), (2.0, 0.05), (5.0, 0.13), (30.0, 0.01)])
def test_cycles_lock_onto_fresh_clouds_and_hold_their_rate(camera_hz, phase_s):
    clouds = phase_s + np.arange(0, 60, 1.0 / camera_hz)
    clouds += np.random.default_rng(0).uniform(-0.01, 0.01, len(clouds)) / camera_hz
    runs = np.array(run_cycles(clouds, period_s=1.0, cycle_s=0.4, end_s=55.0))
    ages = runs[1:, 1]
    assert ages.max() <= 0.25 / camera_hz + 1e-9, ages.max()
    rate = (len(runs) - 1) / (runs[-1, 0] - runs[0, 0])
    assert rate == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("camera_interval_s", [0.49, 0.5, 0.52])
def test_cycles_take_their_cloud_as_it_arrives_when_the_camera_drifts(camera_interval_s):
    """The sim's 2 Hz camera on a sim clock a few % off the wall clock, 10 ms of jitter:
    after the first cycle each runs on a cloud no older than the jitter and the drift over
    the cycle's two intervals, at the camera's pace (one cloud in two)."""
    rng = np.random.default_rng(1)
    clouds = 0.37 + np.arange(0, 120) * camera_interval_s + rng.uniform(-0.01, 0.01, 120)
    runs = np.array(run_cycles(clouds, period_s=1.0, cycle_s=0.64, end_s=55.0))
    drift_s = 2 * max(0.0, 0.5 - camera_interval_s)
    assert runs[1:, 1].max() <= drift_s + 0.02 + 1e-9, runs[:, 1]
    rate = (len(runs) - 1) / (runs[-1, 0] - runs[0, 0])
    assert rate == pytest.approx(1.0 / (2 * camera_interval_s), rel=0.02)


def test_a_slow_camera_is_run_at_its_own_rate_on_each_cloud_as_it_arrives():
    clouds = 0.2 + np.arange(0, 30, 2.5)
    runs = np.array(run_cycles(clouds, period_s=1.0, cycle_s=0.4, end_s=28.0))
    assert len(runs) == len(clouds[clouds <= 28.0])
    assert runs[:, 1].max() == pytest.approx(0.0)


def test_a_cycle_longer_than_the_period_runs_back_to_back_without_a_burst():
    clouds = np.arange(0, 30, 0.5)
    runs = np.array(run_cycles(clouds, period_s=1.0, cycle_s=1.7, end_s=25.0))
    gaps = np.diff(runs[:, 0])
    # late cycles do not wait for a fresher cloud: each starts as the one before ends
    np.testing.assert_allclose(gaps, 1.7, atol=1e-9)
    assert runs[:, 1].max() < 0.5


@pytest.mark.parametrize("cycle_s", [0.55, 0.64, 0.9])
def test_a_rate_above_what_the_cycle_allows_runs_as_fast_as_the_cycle(cycle_s):
    """rate_hz 2 with the sim's 2 Hz camera and cycles of 0.55-0.9 s: one cycle per cycle
    time on the newest cloud, not one per second on every other cloud."""
    clouds = 0.1 + np.arange(0, 60, 0.5)
    runs = np.array(run_cycles(clouds, period_s=0.5, cycle_s=cycle_s, end_s=55.0))
    rate = (len(runs) - 1) / (runs[-1, 0] - runs[0, 0])
    # (just over the period, lateness grows by 0.05 s a cycle: one wait in nine)
    assert 0.95 / cycle_s <= rate <= 1.0 / cycle_s + 1e-9
    assert runs[1:, 1].max() <= 0.5 + 1e-9


@pytest.mark.parametrize("camera_hz, cycle_s", [(5.0, 0.25), (3.0, 0.3), (7.0, 0.2)])
def test_a_rate_the_camera_phase_cannot_give_is_held_on_the_newest_cloud(camera_hz, cycle_s):
    """rate_hz 2 beside a 5 Hz camera: following its phase would run a cycle every three
    intervals (1.67 Hz); counting from the due time holds 2 Hz on clouds under an interval old."""
    clouds = 0.03 + np.arange(0, 60, 1.0 / camera_hz)
    clouds += np.random.default_rng(2).uniform(-0.01, 0.01, len(clouds)) / camera_hz
    runs = np.array(run_cycles(clouds, period_s=0.5, cycle_s=cycle_s, end_s=55.0))
    rate = (len(runs) - 1) / (runs[-1, 0] - runs[0, 0])
    assert rate == pytest.approx(2.0, abs=0.02)
    assert runs[1:, 1].max() <= 1.01 / camera_hz + 1e-9


def test_cycles_follow_the_camera_phase_only_where_that_holds_the_rate():
    assert locks_to_camera(1.0, 0.5) and locks_to_camera(0.5, 0.5) and locks_to_camera(1.0, 1 / 30)
    assert locks_to_camera(1.0, 0.54)                 # two intervals: 1.08 s, within 10 %
    assert not locks_to_camera(0.5, 0.2)              # three intervals: 0.6 s
    assert not locks_to_camera(1.0, 0.44)             # two intervals: 0.88 s
    assert not locks_to_camera(1.0, 2.5)              # a slower camera: no whole multiple
    assert not locks_to_camera(1.0, None)


def test_the_last_cloud_of_a_stopped_camera_is_still_run():
    assert not run_stored_cloud(0.2, 0.5, 1.0)
    assert wait_before_running_s(0.2, 0.5, 1.0) == pytest.approx(0.55)
    assert run_stored_cloud(0.75, 0.5, 1.0)
    # due at 1.0, the stored 0.6 cloud is 4 intervals of 0.1 s old: late, run at once
    runs = run_cycles(np.array([0.0, 0.5, 0.6]), period_s=1.0, cycle_s=0.1, end_s=5.0)
    assert [round(t, 3) for t, _ in runs] == [0.0, 1.0]
    # due at 1.0, the stored 0.75 cloud is one interval of 0.25 s old, less than 1.5: it
    # waits for a cloud that never comes, until 0.75 + 0.375
    runs = run_cycles(np.array([0.0, 0.5, 0.75]), period_s=1.0, cycle_s=0.1, end_s=5.0)
    assert [round(t, 3) for t, _ in runs] == [0.0, 1.125]


def test_the_first_cloud_is_run_at_once():
    assert run_stored_cloud(10.0, None, 1.0)
    assert next_due_s(0.1, 0.0, 0.3, 1.0, None) == pytest.approx(1.1)   # the first cloud's phase
    assert next_due_s(-0.2, 0.0, 0.3, 1.0, 0.5) == pytest.approx(0.8)   # from the arrival
    assert next_due_s(-0.2, 0.0, 0.3, 1.0, 0.4) == pytest.approx(1.0)   # from the due time
    assert next_due_s(0.0, 0.0, 1.2, 1.0, 0.5) == pytest.approx(2.2)
