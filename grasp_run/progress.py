"""A pick's stage clock: the stage it is in, the time each stage took, feedback, and cancel."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

# The stages of a pick in the order they run. WIDTH and SCREENING alternate per candidate
# (each candidate's width is measured, then its motions planned); SNAPSHOT repeats when a
# further detection is screened.
STAGES = ("SNAPSHOT", "WIDTH", "SCREENING", "OPEN", "PRE_GRASP", "APPROACH", "CLOSE", "LIFT")
SCREENING_STAGES = ("SNAPSHOT", "WIDTH", "SCREENING")   # nothing moves in these


@dataclass(frozen=True)
class Feedback:
    """What a pick is doing now. candidate counts from 1 (0: not screening)."""

    stage: str
    detection: int
    candidate: int
    candidates: int
    elapsed_s: float

    def line(self) -> str:
        where = f" candidate {self.candidate}/{self.candidates}" if self.candidate else ""
        return f"{self.elapsed_s:6.1f} s  detection {self.detection}  {self.stage}{where}"


class Cancelled(Exception):
    """The caller cancelled the pick (or grasp_run/stop halted it: by_stop); stage is where
    it was, stopped_q [rad] where the arm was stopped when it was moving (else None)."""

    def __init__(self, stage: str, by_stop: bool = False):
        self.how = "stopped by grasp_run/stop" if by_stop else "cancelled"
        super().__init__(f"{self.how} during {stage}")
        self.stage, self.by_stop = stage, by_stop
        self.stopped_q = None


class PickProgress:
    """Enters stages, sums wall time per stage, publishes feedback on every change, and
    raises Cancelled from check() once the caller asked to stop."""

    def __init__(self, publish: Callable[[Feedback], None] | None = None,
                 cancel_requested: Callable[[], bool] | None = None,
                 clock: Callable[[], float] = time.perf_counter):
        self._publish = publish
        self._cancel_requested = cancel_requested or (lambda: False)
        self.stop_requested: Callable[[], bool] = lambda: False    # grasp_run/stop, set by the node
        self._clock = clock
        self.t0 = clock()
        self.stage = ""
        self.detection = 1
        self._since = self.t0
        self.durations_s: dict[str, float] = {}    # insertion order = order first entered

    @property
    def elapsed_s(self) -> float:
        return self._clock() - self.t0

    def enter(self, stage: str, candidate: int = 0, candidates: int = 0) -> None:
        """Starts `stage` (or a new candidate within it), checks for a cancel first."""
        if stage not in STAGES:
            raise ValueError(f"unknown stage {stage!r}; stages: {STAGES}")
        self.check()
        self._close_stage()
        self.stage = stage
        if self._publish is not None:
            self._publish(Feedback(stage, self.detection, candidate, candidates, self.elapsed_s))

    def finish(self) -> None:
        """Books the time of the stage in progress; the pick is over."""
        self._close_stage()
        self.stage = ""

    def check(self) -> None:
        if self.cancelled:
            raise Cancelled(self.stage or "SNAPSHOT")
        if self.stop_requested():
            raise Cancelled(self.stage or "SNAPSHOT", by_stop=True)

    @property
    def cancelled(self) -> bool:
        return bool(self._cancel_requested())

    def _close_stage(self) -> None:
        now = self._clock()
        if self.stage:
            self.durations_s[self.stage] = self.durations_s.get(self.stage, 0.0) + now - self._since
        self._since = now

    def times_line(self) -> str:
        return ", ".join(f"{k} {v:.2f} s" for k, v in self.durations_s.items())
