"""The detector's view fusion, switched through its parameter service: on for a look-around,
off whenever the scene may change.

Fused views are only sound while nothing on the table moves: a view kept from before a
pick would still show the object the pick took away. A look-around moves only the camera,
so the executor turns the detector's `fuse_views` on at the first look after a reset and
back to 1 (which also empties the detector's memory) when a pick starts or the arm resets.
It uses the standard rcl_interfaces parameter service, as `ros2 param set` does, so the
detector needs no interface of its own and any node with a `fuse_views` parameter works.
"""

from __future__ import annotations

import threading

from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

FUSE_PARAM = "fuse_views"
ANSWER_WAIT_S = 2.0     # wall time for the detector's parameter service to answer


class FusionSwitch:
    """Sets `fuse_views` on the detector node `detector_node` (relative names resolve in the
    executor's namespace). set() blocks its caller, so the answer's callback must be served
    by another thread of the node's executor (a reentrant `callback_group`)."""

    def __init__(self, node: Node, detector_node: str,
                 callback_group: CallbackGroup | None = None):
        self.detector_node = detector_node
        self.client = AsyncParameterClient(node, detector_node, callback_group=callback_group)
        self.views = 1          # what the detector was last set to (1: not fusing)

    def set(self, views: int) -> str:
        """Sets the detector's fuse_views; '' when it took the value, else why not (for the
        answer of the request that asked: the request itself goes on)."""
        if views == self.views:
            return ""
        where = f"{self.detector_node}'s {FUSE_PARAM} := {views}"
        if not self.client.services_are_ready():
            return f"view fusion: {where} not set: its parameter service is not available"
        answered = threading.Event()
        future = self.client.set_parameters([Parameter(FUSE_PARAM, value=views)],
                                            callback=lambda _: answered.set())
        if not answered.wait(ANSWER_WAIT_S) or future.result() is None:
            return f"view fusion: {where} not set: no answer within {ANSWER_WAIT_S:g} s"
        result = future.result().results[0]
        if not result.successful:
            return f"view fusion: {where} refused: {result.reason}"
        self.views = views
        return ""
