"""Guards against orphaned nodes: dying with the launcher, refusing to run beside a namesake."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from typing import TYPE_CHECKING

if TYPE_CHECKING:   # die_with_parent runs first in a wrapper: no rclpy import before it
    from rclpy.node import Node

# The launcher was gone before the node could tie its life to it (as grasp_harness.processes'
# ORPHANED_AT_START for the nodes it starts).
EXIT_ORPHANED = 97

_PR_SET_PDEATHSIG = 1      # linux/prctl.h
ORPHAN_GRACE_S = 1.5       # after the launcher died: time for a clean stop before _exit


def die_with_parent(parent_pid: int, sig: int = signal.SIGINT) -> None:
    """Ties this process's life to its launcher parent_pid (`ros2 run`, `ros2 launch`).

    `ros2 run` killed by SIGTERM or SIGKILL does not pass the signal on: without this its
    node lives on as an orphan, publishing into the next run. Sets the parent-death signal
    (Linux prctl; sig, SIGINT by default, so the node stops cleanly), then checks that the
    parent is still parent_pid: one that died before the prctl left this process reparented,
    and it exits with EXIT_ORPHANED and a message instead of running (also when parent_pid
    is already init while the process group is another's: the launcher died even before
    parent_pid was read; a subreaper other than pid 1 goes unnoticed there). A watchdog thread
    ends the process with EXIT_ORPHANED when it is still alive ORPHAN_GRACE_S after the
    parent went (a node stuck where the signal does not stop it). parent_pid must be read
    with os.getppid() as early as possible (the first lines of the `ros2 run` wrapper).
    Not for processes whose parent may legitimately exit (nohup, a daemonising shell).
    """
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
            err = ctypes.get_errno()
            print(f"warning: cannot set the parent-death signal: {os.strerror(err)}", file=sys.stderr)
    if os.getppid() != parent_pid or _reparented_to_init(parent_pid):
        print(f"launcher {'(now gone)' if parent_pid == 1 else parent_pid} exited before this "
              f"node started; not starting it", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_ORPHANED)
    threading.Thread(target=_orphan_watchdog, args=(parent_pid,), name="orphan_watchdog",
                     daemon=True).start()


def _reparented_to_init(parent_pid: int) -> bool:
    """A launcher that died before parent_pid was read leaves init (1) as the parent while the
    process group is still the launcher's. init as the real launcher (systemd's ExecStart, a
    container's ros2 run as pid 1) makes this process or pid 1 the group's leader."""
    return parent_pid == 1 and os.getpgrp() not in (1, os.getpid())


def _orphan_watchdog(parent_pid: int, period_s: float = 0.2) -> None:
    while os.getppid() == parent_pid:
        time.sleep(period_s)
    time.sleep(ORPHAN_GRACE_S)
    print(f"launcher {parent_pid} exited and this node did not stop within {ORPHAN_GRACE_S} s; "
          f"exiting", file=sys.stderr, flush=True)
    os._exit(EXIT_ORPHANED)


# A node refuses to start beside a running node of the same fully qualified name in its ROS
# domain (an orphan of an earlier start would publish into this run) unless this is "1".
ALLOW_DUPLICATE_ENV = "GRASPNET_ROS_ALLOW_DUPLICATE"
# How long after rclpy.init a node looks for a namesake. Discovery of a running node took
# 0.58-2.6 s here (6 tries, 2 cores under load); the node's own construction (scene, weights)
# counts towards it, so only a fast-building node waits out the rest.
DUPLICATE_WAIT_S = 3.0
# Overrides DUPLICATE_WAIT_S [s], and raises NAMESAKE_ANSWER_S to it: on a loaded machine
# discovery can take longer (a namesake found later is missed, and the node starts as it
# would without the check), and so can matching the namesake's parameter service.
DUPLICATE_WAIT_ENV = "GRASPNET_ROS_DUPLICATE_WAIT_S"


def duplicate_wait_s() -> float:
    try:
        return float(os.environ.get(DUPLICATE_WAIT_ENV, DUPLICATE_WAIT_S))
    except ValueError:
        return DUPLICATE_WAIT_S


def namesakes(node: Node, deadline: float, period_s: float = 0.05) -> int:
    """How many other nodes in the graph have node's fully qualified name, looking until
    time.monotonic() reaches deadline or one is found; 0 once the node's context is shut
    down (a SIGINT or SIGTERM during the look ends the start cleanly)."""
    me = (node.get_name(), node.get_namespace())
    while True:
        try:
            count = sum(1 for n in node.get_node_names_and_namespaces() if n == me) - 1
        except Exception:   # rclpy's RCLError once a signal shut the context down meanwhile
            if not node.context.ok():
                return 0
            raise
        if count > 0 or time.monotonic() >= deadline:
            return max(count, 0)
        time.sleep(period_s)


# How long a namesake seen in the graph has at least to answer before it counts as gone [s].
NAMESAKE_ANSWER_S = 3.0


def namesake_answer_s() -> float:
    """How long a namesake has to answer [s]: NAMESAKE_ANSWER_S, or duplicate_wait_s() when
    that is longer (a machine slow to discover a node is also slow to match its services:
    under a full test run on 2 cores a running sim once failed to answer within 3 s)."""
    return max(NAMESAKE_ANSWER_S, duplicate_wait_s())


def namesake_answers(node: Node, timeout_s: float | None = None, period_s: float = 0.5) -> bool:
    """Whether another node of node's fully qualified name answers its list_parameters
    service within timeout_s, asked every period_s. The graph alone can name a node that is
    gone: one that died without leaving (SIGKILL, os._exit) stays in the graph until its DDS
    lease runs out, and a node that then refused to start would refuse for no reason. node
    itself is not spun here, so only the namesake can answer; the asking node is a hidden
    one (leading underscore) in node's context. timeout_s defaults to namesake_answer_s()."""
    from rcl_interfaces.srv import ListParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node as RclpyNode

    asker = RclpyNode(f"_namesake_check_{os.getpid()}", context=node.context,
                      start_parameter_services=False)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(asker)
    try:
        client = asker.create_client(ListParameters,
                                     f"{node.get_fully_qualified_name()}/list_parameters")
        deadline = time.monotonic() + (namesake_answer_s() if timeout_s is None else timeout_s)
        while node.context.ok() and time.monotonic() < deadline:
            future = client.call_async(ListParameters.Request(depth=1))
            executor.spin_until_future_complete(
                future, timeout_sec=min(period_s, max(0.0, deadline - time.monotonic())))
            if future.done() and future.result() is not None:
                return True
            client.remove_pending_request(future)
        return False
    finally:
        executor.shutdown(timeout_sec=0.5)
        asker.destroy_node()
