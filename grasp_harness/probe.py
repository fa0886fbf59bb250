"""A client-side rclpy node spun in a background thread: wait for messages, call services.

Used by the tests, the demo and the benchmarks to talk to the nodes they start.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from grasp_harness.processes import NodeProcess, wait_until
from ros_common import qos as qos_profiles


class Latest:
    """Keeps the newest message of a subscription and counts arrivals."""

    def __init__(self) -> None:
        self.msg: Any = None
        self.count = 0
        self._cond = threading.Condition()

    def _on_msg(self, msg: Any) -> None:
        with self._cond:
            self.msg = msg
            self.count += 1
            self._cond.notify_all()

    def wait(self, timeout_s: float = 10.0, predicate: Callable[[Any], bool] | None = None,
             newer_than: int = 0) -> Any:
        """The newest message with count > newer_than satisfying predicate, or TimeoutError."""
        def ok() -> bool:
            return self.count > newer_than and self.msg is not None and (
                predicate is None or predicate(self.msg))
        with self._cond:
            if not self._cond.wait_for(ok, timeout=timeout_s):
                raise TimeoutError(f"no matching message within {timeout_s} s "
                                   f"({self.count} received)")
            return self.msg


class RosProbe:
    """A test-side rclpy node spun by a SingleThreadedExecutor in a background thread.

    Its callbacks only store, and calls wait on their futures in the caller's thread, so one
    executor thread serves them all; a MultiThreadedExecutor cost a third of a core here for
    /clock alone, taken from the nodes under test (ros_common.worker_thread says why)."""

    def __init__(self, name: str = "pytest_probe", namespace: str = "") -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, namespace=namespace or None, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stopping = False
        self._held: list[Any] = []   # publishers and subscriptions that forget() destroys
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        while self.context.ok() and not self._stopping:
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except ExternalShutdownException:
                break
            except Exception:  # noqa: BLE001
                # A subscription or client destroyed while the executor waited on it raises
                # InvalidHandle here; the probe must keep spinning for everything else.
                if self._stopping:
                    break

    def latest(self, msg_type: Any, topic: str, qos: Any = None) -> Latest:
        holder = Latest()
        holder.subscription = self.node.create_subscription(
            msg_type, topic, holder._on_msg, qos if qos is not None else qos_profiles.best_effort())
        self._held.append(holder.subscription)
        return holder

    def wait_for_message(self, msg_type: Any, topic: str, timeout_s: float = 10.0,
                         qos: Any = None, predicate: Callable[[Any], bool] | None = None) -> Any:
        holder = self.latest(msg_type, topic, qos)
        try:
            return holder.wait(timeout_s, predicate)
        except TimeoutError as e:
            raise TimeoutError(f"{topic}: {e}") from None
        finally:
            self._held.remove(holder.subscription)
            self.node.destroy_subscription(holder.subscription)

    def publisher(self, msg_type: Any, topic: str, qos: Any = None) -> Any:
        """A publisher held until forget(); asked again for the same topic, type and QoS, the
        same one (two latched publishers would hand a late subscriber two messages)."""
        from rclpy.qos import QoSProfile

        qos = QoSProfile(depth=qos or 10) if qos is None or isinstance(qos, int) else qos
        for entity in self._held:
            if (getattr(entity, "topic_name", None) == self.node.resolve_topic_name(topic)
                    and getattr(entity, "msg_type", None) is msg_type
                    and str(getattr(entity, "qos_profile", None)) == str(qos)
                    and entity in self.node.publishers):
                return entity
        pub = self.node.create_publisher(msg_type, topic, qos)
        self._held.append(pub)
        return pub

    def forget(self) -> None:
        """Destroys the publishers and subscriptions made since the last call: a latched
        publisher left alive would hand its last message to the next test's nodes."""
        held, self._held = self._held, []
        for entity in held:
            if entity in self.node.publishers:
                self.node.destroy_publisher(entity)
            else:
                self.node.destroy_subscription(entity)

    def wait_matched(self, pub: Any, timeout_s: float = 30.0) -> None:
        """Waits until `pub` has matched every subscriber the ROS graph knows of (at least one).

        A count of one is not enough: a node stopped by the previous test can stay in DDS
        discovery for a while, and a message sent only to it is lost.
        """
        def known() -> int:
            return len(self.node.get_subscriptions_info_by_topic(pub.topic_name))

        if not wait_until(lambda: 0 < known() <= pub.get_subscription_count(), timeout_s):
            raise TimeoutError(f"{pub.topic_name}: {pub.get_subscription_count()} of {known()} "
                               f"subscribers matched after {timeout_s} s")

    def call(self, srv_type: Any, name: str, request: Any = None, timeout_s: float = 30.0) -> Any:
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=min(timeout_s, 30.0)):
                raise TimeoutError(f"service {name} not available")
            future = client.call_async(request if request is not None else srv_type.Request())
            done = threading.Event()
            future.add_done_callback(lambda _: done.set())
            if not done.wait(timeout_s):
                raise TimeoutError(f"service {name} gave no answer within {timeout_s} s")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def shutdown(self) -> None:
        self._stopping = True
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)
        self._thread.join(timeout=5.0)


class NodeNotReady(RuntimeError):
    pass


def wait_ready(node_proc: NodeProcess, ros: RosProbe, ready_topic: str | None,
               ready_service: str | None, timeout_s: float) -> None:
    """Blocks until the node publishes ready_topic / serves ready_service, or raises."""
    def ready() -> bool:
        if not node_proc.running():
            return True  # fall through to the 'exited' error below
        if ready_topic and ros.node.count_publishers(ready_topic) == 0:
            return False
        service = ready_service and ros.node.resolve_service_name(ready_service)
        if service and service not in dict(ros.node.get_service_names_and_types()):
            return False
        return True

    ok = wait_until(ready, timeout_s)
    what = " and ".join(x for x in (ready_topic and f"topic {ready_topic}",
                                    ready_service and f"service {ready_service}") if x)
    if not node_proc.running():
        raise NodeNotReady(f"node '{node_proc.name}' exited with code {node_proc.proc.returncode} "
                           f"before it was ready ({what}). Log tail:\n{node_proc.log_tail()}")
    if not ok:
        raise NodeNotReady(f"node '{node_proc.name}' not ready after {timeout_s:.0f} s "
                           f"(waiting for {what}). Log tail:\n{node_proc.log_tail()}")


