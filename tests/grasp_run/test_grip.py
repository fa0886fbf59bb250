"""The close command and the judgement of where the fingers stopped (grip.py)."""

import numpy as np
import pytest

from grasp_run.grip import held_wider, is_open, judge_grip, plan_grip, unmoved_fingers_why
from grasp_run.params import ExecutorParams

P = ExecutorParams()


def test_command_presses_past_the_contact():
    plan = plan_grip(0.05, P)
    assert plan.contact_m == pytest.approx(0.025)
    assert plan.command_m == pytest.approx(0.025 - P.grip_squeeze_m)
    assert plan_grip(0.004, P).command_m == 0.0          # never below fully closed
    # A 40 mm cube closed along its diagonal reads ~56 mm; the command must lie below 40.
    assert 2 * plan_grip(0.0566, P).command_m < 0.040 - P.grip_reach_tolerance_m


def test_fingers_at_the_object_hold():
    plan = plan_grip(0.04, P)
    assert judge_grip(np.array([0.0195, 0.0199]), plan, P) is None
    # off-centre: one finger stopped early, the other ran on to the command and met it
    assert judge_grip(np.array([plan.command_m, 0.040 - plan.command_m]), plan, P) is None


def test_fingers_at_the_command_closed_on_nothing():
    plan = plan_grip(0.04, P)
    why = judge_grip(np.full(2, plan.command_m), plan, P)
    assert why is not None and why.startswith("closed on nothing") and "opening 20.0 mm" in why


def test_box_turned_flat_between_the_pads_holds():
    plan = plan_grip(0.0555, P)         # a 40 mm cube measured along a near-diagonal
    assert judge_grip(np.array([0.0239, 0.0239]), plan, P) is None   # jammed half-turned
    assert judge_grip(np.array([0.020, 0.020]), plan, P) is None     # turned flat


def test_opening_wider_than_measured_is_blocked_early():
    plan = plan_grip(0.04, P)
    why = judge_grip(np.array([0.022, 0.027]), plan, P)
    assert why is not None and why.startswith("blocked early")


def test_both_fingers_pressing_on_a_wider_object_hold_it():
    """The pile bench's case: measured 16.6 mm, both fingers stopped at 21.9 mm."""
    plan = plan_grip(0.0166, P)
    fingers = np.array([0.0219, 0.0219])
    assert judge_grip(fingers, plan, P).startswith("blocked early")
    held = held_wider(fingers, plan, P)
    assert held is not None and held.contact_m == pytest.approx(0.0219)
    assert held.command_m == plan.command_m
    assert judge_grip(fingers, held, P) is None                     # the lift's check holds ...
    assert judge_grip(np.full(2, plan.command_m), held, P).startswith("closed on nothing")  # ... or sees the slip


def test_a_finger_that_never_left_open_is_in_the_way():
    plan = plan_grip(0.026, P)
    assert held_wider(np.array([0.0242, 0.0401]), plan, P) is None   # pile bench: right finger stuck
    assert held_wider(np.array([0.0195, 0.0199]), plan_grip(0.04, P), P) is None  # not wider at all


def test_fingers_that_did_not_move_are_said_held_by_the_object_only_when_it_is_that_wide():
    p = ExecutorParams()
    wide = unmoved_fingers_why(0.0795, plan_grip(0.078, p), p)
    assert wide.endswith("the object fills the whole opening"), wide
    narrow = unmoved_fingers_why(0.0797, plan_grip(0.0537, p), p)
    assert "though the object measured 53.7 mm" in narrow and "fingertips on the table" in narrow, narrow


def test_an_open_command_that_ended_at_or_past_the_full_opening_is_open():
    """A pile round's reset refused 'the gripper stopped at 81.3 mm, short of open (80 mm)'."""
    p = ExecutorParams()
    assert is_open(0.0813, p) and is_open(0.0790, p)
    assert not is_open(0.0410, p) and not is_open(0.0770, p)
