"""Command-line stand-in for `ros2 service call <srv> std_srvs/srv/Trigger` (no ROS CLI here).

    ros-trigger /grasp_run/start [--timeout 120]
    grasp-run-start            # = ros-trigger /grasp_run/start
    grasp-run-reset            # = ros-trigger /grasp_run/reset

Prints `success: ...` and `message: ...`; exits 0 on success, 1 when the service answers
success=false, 2 when the service is not there or does not answer in time.
"""

import argparse
import sys
import time

from ros_common import names


def call_trigger(service: str, timeout_s: float, wait_s: float) -> tuple[bool, str] | None:
    """Calls a std_srvs/Trigger service; None when unavailable or unanswered in time."""
    import rclpy
    from std_srvs.srv import Trigger

    rclpy.init()
    node = rclpy.create_node("trigger_cli")
    try:
        client = node.create_client(Trigger, service)
        if not client.wait_for_service(timeout_sec=wait_s):
            return None
        future = client.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
        if not future.done():
            return None
        return future.result().success, future.result().message
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv: list[str] | None = None, default_service: str | None = None) -> int:
    parser = argparse.ArgumentParser(description="Call a std_srvs/Trigger service.")
    if default_service is None:
        parser.add_argument("service", help="service name, e.g. /grasp_run/start")
    parser.add_argument("--timeout", type=float, default=300.0,
                        help="seconds to wait for the answer (default 300)")
    parser.add_argument("--wait", type=float, default=10.0,
                        help="seconds to wait for the service to appear (default 10)")
    args = parser.parse_args(argv)
    service = default_service or args.service
    t0 = time.monotonic()
    result = call_trigger(service, args.timeout, args.wait)
    if result is None:
        print(f"error: service {service} not available or no answer "
              f"(waited {time.monotonic() - t0:.1f} s); is the node running in this "
              f"ROS_DOMAIN_ID?", file=sys.stderr)
        return 2
    success, message = result
    print(f"success: {success}\nmessage: {message}")
    return 0 if success else 1


def start() -> int:
    return main(default_service=names.START)


def reset() -> int:
    return main(default_service=names.RESET)


if __name__ == "__main__":
    sys.exit(main())
