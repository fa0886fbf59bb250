"""Closing the hand on a measured width, and judging from where the fingers stop whether it holds.

Like franka_gripper's Grasp action: the fingers are commanded well past the object's
surface so they press on it at the force limit, and the judgement is on the opening
between them (the sum of both finger positions; an off-centre object stops one finger
early while the other runs on until it meets it):
- an opening at the command means nothing stopped the fingers: closed on nothing (or the
  object slipped out). The squeeze is deep enough that a box closed along its diagonal,
  which turns flat between the pads, still stops them before the command;
- an opening beyond the measured width plus a tolerance means they stopped early: the
  object is wider than measured, or something is in the way. When both fingers travelled
  in from open before stopping (`held_wider`), both press on what stopped them: the width
  scan under-read the object (in clutter it can find an early plateau on a partly hidden
  face), and with grip_accept_wider the run lifts it and judges the lift against the opening
  where they stopped. A finger that never left the open position is resting on something in
  the way: that close is refused.
The judgement is made when the hand's GripperCommand goal has ended (reached or stalled).
Finger positions are per finger [m], 0 (closed) to 0.04 (open); tolerances on the opening [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_run.params import ExecutorParams
from panda_description import FINGER_MAX_M

# Each finger travelled at least this far in from open: it is pressing on what stopped it.
PRESS_TRAVEL_M = 0.002


@dataclass(frozen=True)
class GripPlan:
    """Where each finger should meet the object, and where it is commanded to go."""

    contact_m: float
    command_m: float

    def describe(self) -> str:
        return (f"object expected at {self.contact_m * 1e3:.1f} mm per finger, "
                f"commanded to {self.command_m * 1e3:.1f} mm")


def plan_grip(width_m: float, params: ExecutorParams) -> GripPlan:
    """Contact at w/2; command grip_squeeze_m past it (never below fully closed)."""
    contact = float(np.clip(width_m / 2, 0.0, FINGER_MAX_M))
    return GripPlan(contact, max(contact - params.grip_squeeze_m, 0.0))


def judge_grip(fingers_m: np.ndarray, plan: GripPlan, params: ExecutorParams) -> str | None:
    """None when the fingers stopped on something no wider than measured, else why not."""
    f = np.asarray(fingers_m, dtype=float)
    opening, width = float(f.sum()), 2 * plan.contact_m
    shown = (f"opening {opening * 1e3:.1f} mm (fingers at {np.round(f * 1e3, 1).tolist()} mm) "
             f"for a measured width of {width * 1e3:.1f} mm")
    if opening <= 2 * plan.command_m + params.grip_reach_tolerance_m:
        return (f"closed on nothing: {shown}; the fingers reached their command "
                f"({2 * plan.command_m * 1e3:.1f} mm): the object is not between them, or slipped out")
    if opening > width + params.grip_tolerance_outer_m:
        return (f"blocked early: {shown}, more than {params.grip_tolerance_outer_m * 1e3:.0f} mm "
                "wider: the object is wider than measured, or something is in the way")
    return None


def held_wider(fingers_m: np.ndarray, plan: GripPlan, params: ExecutorParams) -> GripPlan | None:
    """For a close judged 'blocked early' whose fingers both travelled PRESS_TRAVEL_M in from
    open: the plan re-referenced to the opening where they stopped. None otherwise."""
    f = np.asarray(fingers_m, dtype=float)
    opening = float(f.sum())
    if opening <= 2 * plan.contact_m + params.grip_tolerance_outer_m:
        return None
    if np.any(FINGER_MAX_M - f < PRESS_TRAVEL_M):
        return None
    return GripPlan(opening / 2, plan.command_m)


def unmoved_fingers_why(opening_m: float, plan: GripPlan, params: ExecutorParams) -> str:
    """Why fingers that did not move on the close command were held there: an object as wide
    as the opening fills it; a narrower one cannot, so the fingertips met something else
    (the table under a flat object, or a neighbour)."""
    head = f"the fingers did not move on the close command (opening {opening_m * 1e3:.1f} mm)"
    width = 2 * plan.contact_m
    if width >= opening_m - params.grip_tolerance_outer_m:
        return f"{head}: the object fills the whole opening"
    return (f"{head}, though the object measured {width * 1e3:.1f} mm: something else holds "
            "them, the fingertips on the table or on a neighbouring object")


def is_open(opening_m: float, params: ExecutorParams) -> bool:
    """An open command's end counts as open at the full opening, whatever the goal's result
    says: a goal that ends stalled with the fingers at or past their limit (a neighbour
    pressing on a finger from outside) left nothing between them."""
    return opening_m >= 2 * FINGER_MAX_M - params.grip_reach_tolerance_m
