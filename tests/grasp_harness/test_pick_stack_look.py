"""The whole stack on an empty table: with no grasp anywhere, the camera looks from every
look-around pose, the answer says where it looked, the detector fuses the views meanwhile, and
reset brings the arm home and turns the fusion off."""

from pathlib import Path

import pytest

from grasp_harness.pick_stack import PickStack, StackOptions


@pytest.mark.ros
def test_nothing_to_grasp_looks_from_every_pose_then_says_where(tmp_path: Path,
                                                                session_environment):
    stack = PickStack(StackOptions(world="pick_place"), tmp_path)
    try:
        stack.start()
        for obj in stack.objects():
            stack.remove(obj.name)
        att = stack.attempt(grasp_timeout_s=4.0, looks=3)
        assert att.stage == "no_grasp" and not att.success, att.message
        assert "the pose the arm was in" in att.message, att.message
        for k in (1, 2, 3):
            assert f"look-around pose {k} of 3" in att.message, att.message
        assert att.message.count("the detector fuses the last 3 views") == 1, att.message
        assert detector_fuse_views(stack) == 3
        done, message = stack.reset_arm()
        assert done and "observation pose" in message, message
        assert detector_fuse_views(stack) == 1
    finally:
        left = stack.stop()
    assert left == [], f"processes left behind by {left}"


def detector_fuse_views(stack: PickStack) -> int:
    from rcl_interfaces.srv import GetParameters
    res = stack.ros.call(GetParameters, "/graspnet_detector/get_parameters",
                         GetParameters.Request(names=["fuse_views"]))
    return res.values[0].integer_value
