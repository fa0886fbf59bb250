"""The pick's stage clock: durations per stage, feedback on each change, cancel as an exception."""

import pytest

from grasp_run.progress import STAGES, Cancelled, PickProgress


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_durations_sum_per_stage_and_feedback_follows_every_change():
    clock, seen = FakeClock(), []
    p = PickProgress(publish=seen.append, clock=clock)
    p.enter("SNAPSHOT")
    clock.t += 0.5
    for k in (1, 2):
        p.enter("WIDTH", k, 2)
        clock.t += 0.25
        p.enter("SCREENING", k, 2)
        clock.t += 1.0
    p.enter("OPEN")
    clock.t += 0.75
    p.finish()
    assert p.durations_s == {"SNAPSHOT": 0.5, "WIDTH": 0.5, "SCREENING": 2.0, "OPEN": 0.75}
    assert p.elapsed_s == pytest.approx(sum(p.durations_s.values()))
    assert [(f.stage, f.candidate) for f in seen] == [("SNAPSHOT", 0), ("WIDTH", 1), ("SCREENING", 1),
                                                      ("WIDTH", 2), ("SCREENING", 2), ("OPEN", 0)]
    assert seen[3].elapsed_s == pytest.approx(1.75) and "candidate 2/2" in seen[3].line()


def test_a_cancel_is_raised_at_the_next_check_with_the_stage():
    asked = []
    p = PickProgress(cancel_requested=lambda: bool(asked))
    p.enter("SCREENING", 1, 3)
    p.check()
    asked.append(True)
    with pytest.raises(Cancelled) as e:
        p.check()
    assert e.value.stage == "SCREENING" and e.value.stopped_q is None
    with pytest.raises(Cancelled):      # entering the next stage checks first
        p.enter("OPEN")
    assert p.stage == "SCREENING"


def test_unknown_stage_is_refused():
    with pytest.raises(ValueError, match="HOLD"):
        PickProgress().enter("HOLD")
    assert STAGES[0] == "SNAPSHOT" and STAGES[-1] == "LIFT"
