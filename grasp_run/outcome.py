"""What a pick is asked to do (PickOptions) and what it reports (PickOutcome), free of ROS."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasp_run.screening import Selection

# grasp_interfaces/action/Pick goal constants (kept equal by tests/grasp_run/test_outcome.py).
POLICY_DEFAULT, POLICY_TOP1, POLICY_ALL = 0, 1, 2
POLICY_NAMES = {POLICY_DEFAULT: "the first max_candidates", POLICY_TOP1: "the top-1 only",
                POLICY_ALL: "every candidate"}
ALL_CANDIDATES = 1 << 30


@dataclass(frozen=True)
class PickOptions:
    """candidate_policy: which candidates of a detection are screened; detections: how
    many detections are screened before the pick gives up (0 counts as 1)."""

    candidate_policy: int = POLICY_DEFAULT
    detections: int = 1

    def problem(self) -> str | None:
        """Why this goal cannot run, or None."""
        if self.candidate_policy not in POLICY_NAMES:
            known = ", ".join(f"{k} ({v})" for k, v in POLICY_NAMES.items())
            return f"candidate_policy {self.candidate_policy} is not one of {known}"
        return None

    @property
    def detection_count(self) -> int:
        return max(1, int(self.detections))

    def describe(self) -> str:
        """The goal's fields as one line (what grasp_run/events says was asked)."""
        name = POLICY_NAMES.get(self.candidate_policy, "?")
        return f"candidate_policy {self.candidate_policy} ({name}), detections {self.detection_count}"

    def max_candidates(self) -> int | None:
        """The screening limit; None: the executor's max_candidates parameter."""
        return {POLICY_DEFAULT: None, POLICY_TOP1: 1, POLICY_ALL: ALL_CANDIDATES}[self.candidate_policy]


@dataclass
class PickOutcome:
    """The end of one pick: its report (the Trigger answer), where it failed, the time per
    stage, and the chosen candidate when there was one."""

    success: bool
    message: str
    failed_stage: str = ""
    cancelled: bool = False
    stage_durations_s: dict[str, float] = field(default_factory=dict)
    elapsed_s: float = 0.0
    detections_screened: int = 0
    selection: Selection | None = None
    stamp_ns: int = 0                       # the chosen detection's (its cloud's) stamp
    stopped_q: np.ndarray | None = None     # arm joints [rad] where a cancel stopped it
