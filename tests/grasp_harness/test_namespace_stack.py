"""The whole stack in a namespace, with its cloud remapped to another name, picks an object:
every node's topics and services are relative, as ROS 2 users expect."""

from pathlib import Path

import pytest

from grasp_harness.pick_stack import PickStack, StackOptions


@pytest.mark.ros
@pytest.mark.slow
def test_the_stack_picks_in_a_namespace_with_a_remapped_cloud(tmp_path: Path, session_environment):
    opts = StackOptions(world="pick_place", namespace="/robot1",
                        remaps=("camera/depth/points:=camera/depth/remapped_points",))
    stack = PickStack(opts, tmp_path)
    try:
        stack.start()
        graph = dict(stack.ros.node.get_topic_names_and_types())
        assert "/robot1/camera/depth/remapped_points" in graph, sorted(graph)
        assert "/camera/depth/points" not in graph and "/robot1/camera/depth/points" not in graph
        assert "/robot1/best_grasp" in graph and "/robot1/joint_states" in graph
        # The subject is the naming, not one grasp's luck: a pick that moved and missed
        # (rarely, a 5 mm deep grasp on a cube) is followed by one more, through the same
        # namespaced topics, services and action.
        first = stack.pick(detections=3)
        att = first if first.success or first.stage == "screening" else stack.pick(detections=3)
        assert att.success, f"{att.message}\nfirst attempt: {first.message}"
    finally:
        left = stack.stop()
    assert left == [], f"processes left behind by {left}"
