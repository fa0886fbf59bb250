"""Long service and action callbacks on a thread of their own, awaited by a single-threaded executor.

A node whose requests take seconds (a pick waits on joint states, trajectories and gripper
goals) needs its subscriptions served meanwhile. rclpy's MultiThreadedExecutor does that,
but it hands every message to a thread pool and rebuilds its wait set in Python for each:
an idle node fed /clock (100 Hz), /tf and /joint_states (60 Hz each) spent 0.58 of a core on
it, against 0.15 under a SingleThreadedExecutor (benchmarks/bench_executor_idle.py, record
benchmarks/results/executor-idle.json). So the callbacks stay on the single executor
thread, and a long one is written as a coroutine that awaits `in_thread(node, work)`: the
work runs on a new thread while the executor goes on.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TypeVar

from rclpy.node import Node
from rclpy.task import Future

T = TypeVar("T")


async def in_thread(node: Node, work: Callable[[], T], name: str = "request") -> T:
    """work()'s result (or its exception, raised here), computed on a thread of its own.

    rclpy holds a callback's group until its coroutine returns: give the awaiting callback a
    ReentrantCallbackGroup (or a group of its own), else the other callbacks of its group
    wait for the work as before.

    The future belongs to the node's executor, so its completion wakes that executor, which
    then resumes the awaiting coroutine at once rather than at its next message."""
    done: Future = Future(executor=node.executor)
    # A done callback is what makes the executor schedule a task, and so wake, when the
    # result is set from another thread; without one, the coroutine waits for the next wake.
    done.add_done_callback(lambda _: None)

    def run() -> None:
        try:
            done.set_result(work())
        except BaseException as e:  # noqa: BLE001 - handed to the awaiting coroutine
            done.set_exception(e)

    threading.Thread(target=run, name=f"{node.get_name()}:{name}", daemon=True).start()
    return await done
