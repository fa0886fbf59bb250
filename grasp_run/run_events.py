"""The executor's grasp_run/events topic: each request, pick stage and answer as a RunEvent.

The Pick action's goal and result, and the Trigger services' requests and answers, travel
on services that neither a topic viewer nor a recording sees; these events repeat them on
a topic, together with the stamp of the cloud a pick froze, so a viewer can say what the
executor is doing and a recording keeps every pick's request, answer and cloud.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose
from grasp_interfaces.msg import RunEvent
from rclpy.node import Node

from grasp_run.outcome import PickOutcome
from grasp_run.progress import Feedback
from grasp_run.ros_convert import pose_stamped
from grasp_run.screening import Selection
from ros_common import names
from ros_common.qos import reliable
from ros_common.stamps import stamp_from_ns

# Reliable and deep enough for a whole pick's stages (about 10 + 2 per candidate screened),
# so a slow reader loses none of them.
EVENTS_DEPTH = 50


class RunEvents:
    """Publishes RunEvents; remembers the cloud the current pick froze (frozen())."""

    def __init__(self, node: Node, frame_id: str):
        self._node, self._frame_id = node, frame_id
        self._pub = node.create_publisher(RunEvent, names.EVENTS, reliable(EVENTS_DEPTH))
        self._cloud_stamp = Time()
        self._chosen: tuple[Pose, float] | None = None

    def request(self, request: str, detail: str = "") -> None:
        """A request arrived (it may still be refused as busy)."""
        self._publish(RunEvent(kind=RunEvent.REQUEST, request=request, detail=detail), own_run=False)

    def begin(self) -> None:
        """A run starts: forget the previous pick's cloud and candidate."""
        self._cloud_stamp = Time()
        self._chosen: tuple[Pose, float] | None = None

    def chose(self, sel: Selection) -> None:
        """The pick chose this candidate; its later events carry its pose and width."""
        self._chosen = (pose_stamped(sel.candidate.R, sel.candidate.t, "", Time()).pose, float(sel.width_m))

    def frozen(self, cloud_stamp_ns: int) -> None:
        """The pick froze the cloud stamped so; every later event of the run carries it."""
        self._cloud_stamp = stamp_from_ns(cloud_stamp_ns)

    def stage(self, request: str, fb: Feedback) -> None:
        self._publish(RunEvent(kind=RunEvent.STAGE, request=request, stage=fb.stage,
                               detail=fb.line().strip()))

    def answer(self, request: str, success: bool, message: str, own_run: bool = True) -> None:
        """An answer; own_run False: a refusal (busy) that is not the running pick's answer."""
        self._publish(RunEvent(kind=RunEvent.ANSWER, request=request, success=success,
                               message=message), own_run)

    def pick_answer(self, request: str, outcome: PickOutcome, own_run: bool = True) -> None:
        """A pick's answer, with the chosen candidate's pose and measured width when there is one."""
        if own_run and outcome.selection is not None:
            self.chose(outcome.selection)
        self._publish(RunEvent(kind=RunEvent.ANSWER, request=request, success=outcome.success,
                               message=outcome.message, stage=outcome.failed_stage), own_run)

    def _publish(self, event: RunEvent, own_run: bool = True) -> None:
        """own_run: the event belongs to the run in progress, so it carries its frozen cloud."""
        event.header.stamp = self._node.get_clock().now().to_msg()
        event.header.frame_id = self._frame_id
        if own_run:
            event.cloud_stamp = self._cloud_stamp
            if self._chosen is not None:
                event.has_grasp = True
                event.grasp, event.width = self._chosen
        self._pub.publish(event)
