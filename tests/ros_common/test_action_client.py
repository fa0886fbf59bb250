"""SafeActionClient: a goal answered before its sender recorded it still completes."""

from __future__ import annotations

import threading
import time

import pytest

pytestmark = pytest.mark.ros

from control_msgs.action import GripperCommand  # noqa: E402
from rclpy.action import ActionClient, ActionServer  # noqa: E402

from ros_common.action_client import SafeActionClient  # noqa: E402


class SlowToRecord:
    """The client's rcl handle, holding the sender for 0.3 s after each request is sent: the
    window in which the probe's executor thread takes the server's answer."""

    def __init__(self, handle) -> None:
        self._handle = handle

    def __getattr__(self, name):
        return getattr(self._handle, name)

    def _delayed(self, send, request):
        sequence_number = send(request)
        time.sleep(0.3)
        return sequence_number

    def send_goal_request(self, request):
        return self._delayed(self._handle.send_goal_request, request)

    def send_result_request(self, request):
        return self._delayed(self._handle.send_result_request, request)


def finish(goal_handle):
    goal_handle.succeed()
    result = GripperCommand.Result()
    result.reached_goal = True
    return result


def answered(future, timeout_s: float) -> bool:
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    return done.wait(timeout_s)


@pytest.mark.parametrize("client_type, completes", [(SafeActionClient, True), (ActionClient, False)])
def test_a_goal_answered_while_its_sender_records_it(ros, client_type, completes):
    action = f"/race_{client_type.__name__}"
    server = ActionServer(ros.node, GripperCommand, action, finish)
    client = client_type(ros.node, GripperCommand, action)
    try:
        assert client.wait_for_server(timeout_sec=10.0)
        client._client_handle = SlowToRecord(client._client_handle)
        sent = client.send_goal_async(GripperCommand.Goal())
        # rclpy's own client drops the early answer: this case shows the window is real.
        assert answered(sent, 5.0) is completes
        if completes:
            assert sent.result().accepted
            result = sent.result().get_result_async()
            assert answered(result, 5.0) and result.result().result.reached_goal
    finally:
        client.destroy()
        server.destroy()
