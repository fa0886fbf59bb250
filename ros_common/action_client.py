"""An rclpy ActionClient whose goal, cancel and result futures always complete."""

from __future__ import annotations

import threading

from rclpy.action import ActionClient


class SafeActionClient(ActionClient):
    """rclpy's ActionClient (Jazzy wheels) sends a request and only then records its
    sequence number. When another executor thread takes the answer in between, the answer is
    dropped ("Ignoring unexpected goal response ...") and the future never completes, while
    the server goes on with the goal (rclpy issue 1123, fixed upstream in late 2025 but not
    in these wheels). Here sending and recording happen under one lock, and the answer is
    handled only once that lock is free, so it always finds its request."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._request_lock = threading.Lock()

    def send_goal_async(self, goal, feedback_callback=None, goal_uuid=None):
        with self._request_lock:
            return super().send_goal_async(goal, feedback_callback, goal_uuid)

    def _cancel_goal_async(self, goal_handle):
        with self._request_lock:
            return super()._cancel_goal_async(goal_handle)

    def _get_result_async(self, goal_handle):
        with self._request_lock:
            return super()._get_result_async(goal_handle)

    async def execute(self, taken_data):
        # The answer is already taken; waiting here only lets its sender finish recording.
        with self._request_lock:
            pass
        return await super().execute(taken_data)
