"""in_thread: a long service callback under a SingleThreadedExecutor leaves the node served."""

from __future__ import annotations

import threading
import time

import pytest

pytestmark = pytest.mark.ros

import rclpy  # noqa: E402
from rclpy.callback_groups import ReentrantCallbackGroup  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from std_msgs.msg import Int32  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from ros_common.worker_thread import in_thread  # noqa: E402

WORK_S = 1.0


@pytest.fixture
def server():
    """A node of its own context whose /worker_test/slow answers after WORK_S of work in a
    thread, and which counts /worker_test/ticks meanwhile (arrival times, monotonic [s])."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("worker_thread_server", context=ctx)
    ticks: list[float] = []
    node.create_subscription(Int32, "/worker_test/ticks", lambda _m: ticks.append(time.monotonic()), 50)

    def work() -> str:
        time.sleep(WORK_S)
        return f"worked on {threading.current_thread().name}"

    async def slow(_req, res):
        res.success, res.message = True, await in_thread(node, work, "slow")
        return res

    # Reentrant, as in the executor node: a callback group is held while its coroutine
    # awaits, so a mutually exclusive one would keep the group's other callbacks waiting.
    node.create_service(Trigger, "/worker_test/slow", slow, callback_group=ReentrantCallbackGroup())
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()
    yield node, executor, ticks
    executor.shutdown(timeout_sec=2.0)
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    spin.join(5.0)


def test_a_long_request_runs_in_a_thread_while_messages_keep_arriving(ros, server):
    _node, _executor, ticks = server
    pub = ros.publisher(Int32, "/worker_test/ticks", 50)
    stop = threading.Event()

    def publish() -> None:
        while not stop.is_set():
            pub.publish(Int32(data=1))
            time.sleep(0.02)

    feeder = threading.Thread(target=publish, daemon=True)
    feeder.start()
    try:
        deadline = time.monotonic() + 10.0
        while not ticks and time.monotonic() < deadline:      # matched and flowing
            time.sleep(0.05)
        t0 = time.monotonic()
        res = ros.call(Trigger, "/worker_test/slow", timeout_s=20.0)
        t1 = time.monotonic()
    finally:
        stop.set()
        feeder.join(2.0)
    assert res.success and res.message == "worked on worker_thread_server:slow"
    assert t1 - t0 >= WORK_S
    during = [t for t in ticks if t0 + 0.2 <= t <= t0 + WORK_S - 0.2]
    # 50 Hz for 0.6 s: the executor thread was free to take them while the work ran.
    assert len(during) >= 15, f"{len(during)} ticks taken while the request worked"


def test_the_work_s_exception_is_raised_in_the_awaiting_coroutine(server):
    node, executor, _ticks = server

    def fail() -> None:
        raise ValueError("no such object")

    async def caller() -> str:
        try:
            await in_thread(node, fail)
        except ValueError as e:
            return f"caught: {e}"
        return "not raised"

    task = executor.create_task(caller())
    deadline = time.monotonic() + 10.0
    while not task.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert task.done() and task.result() == "caught: no such object"
