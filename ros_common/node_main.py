"""The `main()` every node shares: init, build, refuse bad parameters, spin, clean up."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from ros_common.params import ParameterError
from ros_common.process_guard import (
    ALLOW_DUPLICATE_ENV,
    duplicate_wait_s,
    namesake_answer_s,
    namesake_answers,
    namesakes,
)

EXIT_OK = 0
EXIT_STARTUP = 1        # a StartupError's default (e.g. the detector's missing weights)
EXIT_BAD_PARAMS = 2
EXIT_DUPLICATE = 2      # a node of the same name already runs in this ROS domain


class StartupError(RuntimeError):
    """The node cannot start; the message says why and what to do. main() exits with
    `exit_code` after logging it as fatal."""

    exit_code = EXIT_STARTUP


def _spin(node: Node, executor: Executor) -> None:
    executor.spin()


def run_node(make_node: Callable[[Sequence[str]], Node], argv: Sequence[str] | None = None, *,
             name: str, executor_factory: Callable[[], Executor] = SingleThreadedExecutor,
             spin: Callable[[Node, Executor], None] = _spin) -> int:
    """Runs one node until Ctrl-C or shutdown and returns the process exit status.

    make_node(argv) builds the node (argv: the command line rclpy.init was given; the
    parameters read it, see ros_common.params). Invalid parameters: each is logged as fatal
    under `name` and the status is 2; a StartupError: its message, its exit_code; another node
    of the same fully qualified name in the ROS domain (seen within process_guard.duplicate_wait_s() of the
    start, unless ALLOW_DUPLICATE_ENV is 1) that answers a service call: logged as fatal,
    status 2; one that does not answer is only warned about (a dead process's graph entry). spin(node,
    executor) serves the node (default executor.spin()); the node's destroy_node() stops
    whatever it runs besides the executor.
    """
    args = list(argv if argv is not None else sys.argv)
    rclpy.init(args=args)
    log = rclpy.logging.get_logger(name)
    node = None
    look_until = time.monotonic() + duplicate_wait_s()
    try:
        try:
            node = make_node(args)
        except ParameterError as e:
            for param, why in e.problems.items():
                log.fatal(f"invalid parameter {param}: {why}")
            return EXIT_BAD_PARAMS
        except StartupError as e:
            log.fatal(str(e))
            return e.exit_code
        if os.environ.get(ALLOW_DUPLICATE_ENV) != "1" and namesakes(node, look_until):
            domain = os.environ.get("ROS_DOMAIN_ID", "0")
            if namesake_answers(node):
                log.fatal(f"a node named {node.get_fully_qualified_name()} already runs in ROS "
                          f"domain {domain} (left over from an earlier start?): not starting a "
                          f"second one. Stop it, run this one in another namespace or domain, or "
                          f"set {ALLOW_DUPLICATE_ENV}=1 to start anyway.")
                return EXIT_DUPLICATE
            log.warning(f"the graph of ROS domain {domain} names another "
                        f"{node.get_fully_qualified_name()}, but it did not answer within "
                        f"{namesake_answer_s():.0f} s (a process that died without leaving the "
                        f"graph, kept there until its DDS lease ends): starting")
        if not node.context.ok():      # stopped while it looked for namesakes
            return EXIT_OK
        executor = executor_factory()
        executor.add_node(node)
        try:
            spin(node, executor)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            executor.shutdown(timeout_sec=1.0)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return EXIT_OK
