"""Pick goal options: the policies equal the action's constants; bad ones are named."""

from grasp_interfaces.action import Pick

from grasp_run.outcome import ALL_CANDIDATES, POLICY_ALL, POLICY_DEFAULT, POLICY_TOP1, PickOptions


def test_policies_are_the_actions_constants():
    assert (POLICY_DEFAULT, POLICY_TOP1, POLICY_ALL) == (Pick.Goal.POLICY_DEFAULT, Pick.Goal.POLICY_TOP1,
                                                         Pick.Goal.POLICY_ALL)


def test_policy_limits_and_detections():
    assert PickOptions().max_candidates() is None               # the executor's parameter
    assert PickOptions(POLICY_TOP1).max_candidates() == 1
    assert PickOptions(POLICY_ALL).max_candidates() == ALL_CANDIDATES
    assert PickOptions(detections=0).detection_count == 1 and PickOptions(detections=3).detection_count == 3
    assert PickOptions().problem() is None


def test_unknown_policy_is_named():
    why = PickOptions(candidate_policy=7).problem()
    assert "candidate_policy 7" in why and "1 (the top-1 only)" in why
