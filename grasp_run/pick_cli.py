"""grasp-run-pick: sends a Pick goal to grasp_run/pick and shows its progress live.

    grasp-run-pick                         # the executor's defaults (= /grasp_run/start)
    grasp-run-pick --policy top1 --detections 3
    grasp-run-pick --action /robot1/grasp_run/pick

The feedback is one line that is rewritten in place on a terminal (one line per change
otherwise); Ctrl-C cancels the goal and prints where the pick stopped. Exits 0 when the
pick succeeded, 1 when it failed or was cancelled, 2 when no executor answers or the
goal is rejected (one is already running).
"""

from __future__ import annotations

import argparse
import sys
import time

from grasp_run.progress import Feedback
from ros_common import names

POLICIES = {"default": 0, "top1": 1, "all": 2}   # grasp_interfaces/action/Pick constants


class ProgressLine:
    """Prints feedback lines: rewritten in place on a terminal, appended otherwise."""

    def __init__(self, stream=sys.stdout):
        self.stream, self.tty, self.last, self.width = stream, stream.isatty(), "", 0

    def show(self, text: str) -> None:
        if text == self.last:
            return
        self.last = text
        if self.tty:
            self.stream.write("\r" + text.ljust(self.width))
            self.width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def end(self) -> None:
        if self.tty and self.last:
            self.stream.write("\n")


def feedback_text(fb) -> str:
    return Feedback(fb.stage, fb.detection, fb.candidate, fb.candidates, fb.elapsed_s).line()


def result_text(res) -> str:
    stages = ", ".join(f"{n} {d:.2f} s" for n, d in zip(res.stage_names, res.stage_durations_s))
    return (f"success: {res.success}\nfailed_stage: {res.failed_stage or '-'}\n"
            f"elapsed: {res.elapsed_s:.2f} s ({stages})\nmessage: {res.message}")


def run_goal(action: str, policy: int, detections: int, wait_s: float, timeout_s: float) -> int:
    import rclpy
    from grasp_interfaces.action import Pick
    from rclpy.signals import SignalHandlerOptions

    from ros_common.action_client import SafeActionClient

    # Python's own SIGINT handling, so Ctrl-C raises KeyboardInterrupt with the context
    # still up, and the goal can be cancelled.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("grasp_run_pick_cli")
    line = ProgressLine()
    try:
        client = SafeActionClient(node, Pick, action)
        if not client.wait_for_server(timeout_sec=wait_s):
            print(f"error: no Pick action server at {action} within {wait_s:g} s; is the executor "
                  "running in this ROS_DOMAIN_ID?", file=sys.stderr)
            return 2
        sent = client.send_goal_async(Pick.Goal(candidate_policy=policy, detections=detections),
                                      feedback_callback=lambda m: line.show(feedback_text(m.feedback)))
        rclpy.spin_until_future_complete(node, sent, timeout_sec=wait_s)
        handle = sent.result() if sent.done() else None
        if handle is None or not handle.accepted:
            print(f"error: the goal was {'rejected' if handle else 'not answered'}: the executor is busy "
                  "with another run (or not answering)", file=sys.stderr)
            return 2
        result = handle.get_result_async()
        deadline = time.monotonic() + timeout_s
        try:
            while not result.done() and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.1)
        except KeyboardInterrupt:
            line.show("cancelling ...")
            handle.cancel_goal_async()
            rclpy.spin_until_future_complete(node, result, timeout_sec=30.0)
        line.end()
        if not result.done():
            print(f"error: no result within {timeout_s:g} s", file=sys.stderr)
            return 2
        res = result.result().result
        print(result_text(res))
        return 0 if res.success else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--action", default="/" + names.PICK, help="action name (default /grasp_run/pick)")
    parser.add_argument("--policy", choices=sorted(POLICIES), default="default",
                        help="candidates screened: the executor's max_candidates (default), the "
                             "top-1 only, or all")
    parser.add_argument("--detections", type=int, default=1,
                        help="detections screened before giving up (default 1)")
    parser.add_argument("--wait", type=float, default=10.0, help="seconds to wait for the executor")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds to wait for the result")
    args = parser.parse_args(argv)
    if args.detections < 1:
        parser.error("--detections must be at least 1")
    return run_goal(args.action, POLICIES[args.policy], args.detections, args.wait, args.timeout)


if __name__ == "__main__":
    sys.exit(main())
