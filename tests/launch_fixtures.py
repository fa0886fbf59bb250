"""Real node processes for tests: own process group, own log, readiness wait, clean stop."""

from __future__ import annotations

import fcntl
import os
import random
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

REPO_ROOT = Path(__file__).resolve().parents[1]


def claim_domain_id(lock_dir: Path = Path("/tmp")) -> tuple[int, Any]:
    """A ROS_DOMAIN_ID no other test session on this machine holds (flock on a file).

    Domains 100..199 stay clear of the default 0 and of env.sh's 42. The returned file
    object must stay open for as long as the domain is in use.
    """
    ids = list(range(100, 200))
    random.shuffle(ids)
    for domain in ids:
        f = open(lock_dir / f"graspnet_ros_domain_{domain}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return domain, f
        except OSError:
            f.close()
    raise RuntimeError("no free ROS_DOMAIN_ID in 100..199")


def ros_environment(domain_id: int) -> dict[str, str]:
    """What a node process needs: the venv's ament prefix, the RMW, a private domain."""
    env = {
        "ROS_DOMAIN_ID": str(domain_id),
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        # Discovery stays on loopback: tests never talk to other hosts.
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "PYTHONUNBUFFERED": "1",
    }
    prefix = sys.prefix
    paths = os.environ.get("AMENT_PREFIX_PATH", "")
    if prefix not in paths.split(":"):
        env["AMENT_PREFIX_PATH"] = prefix + (":" + paths if paths else "")
    return env


def group_members(pgid: int) -> list[int]:
    """PIDs of live (non-zombie) processes whose process group is pgid."""
    members = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        # Fields after the parenthesised command: state ppid pgrp ...
        rest = stat[stat.rfind(")") + 2:].split()
        if int(rest[2]) == pgid and rest[0] != "Z":
            members.append(int(entry.name))
    return members


@dataclass
class NodeProcess:
    """One node started as `python <argv>` in a new session (so its own process group)."""

    name: str
    argv: list[str]
    log_path: Path
    env: dict[str, str]
    proc: subprocess.Popen | None = field(default=None, repr=False)

    def start(self) -> "NodeProcess":
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(
            [sys.executable, *self.argv], cwd=REPO_ROOT, env=self.env,
            stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True)
        return self

    @property
    def pid(self) -> int:
        assert self.proc is not None
        return self.proc.pid

    @property
    def pgid(self) -> int:
        return self.pid  # start_new_session makes the child its group's leader

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def log_tail(self, n: int = 40) -> str:
        try:
            lines = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return "(no log)"
        return "\n".join(lines[-n:])

    def stop(self, grace_s: float = 10.0) -> int | None:
        """SIGINT to the whole group, SIGKILL whatever is left after grace_s; returns rc."""
        if self.proc is None:
            return None
        if self.running():
            _signal_group(self.pgid, signal.SIGINT)
            try:
                self.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                pass
        deadline = time.monotonic() + grace_s
        while group_members(self.pgid) and time.monotonic() < deadline:
            time.sleep(0.05)
        if group_members(self.pgid) or self.running():
            _signal_group(self.pgid, signal.SIGKILL)
            self.proc.wait(timeout=5)
        self._log.close()
        return self.proc.returncode


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except ProcessLookupError:
        pass


def wait_until(condition: Callable[[], bool], timeout_s: float, period_s: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(period_s)
    return condition()


class NodeNotReady(RuntimeError):
    pass


def wait_ready(node_proc: NodeProcess, ros: "RosProbe", ready_topic: str | None,
               ready_service: str | None, timeout_s: float) -> None:
    """Blocks until the node publishes ready_topic / serves ready_service, or raises."""
    def ready() -> bool:
        if not node_proc.running():
            return True  # fall through to the 'exited' error below
        if ready_topic and ros.node.count_publishers(ready_topic) == 0:
            return False
        if ready_service and ready_service not in dict(ros.node.get_service_names_and_types()):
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
    """A test-side rclpy node spun by a MultiThreadedExecutor in a background thread."""

    def __init__(self, name: str = "pytest_probe") -> None:
        import rclpy
        from rclpy.executors import MultiThreadedExecutor

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def latest(self, msg_type: Any, topic: str, qos: Any = None) -> Latest:
        holder = Latest()
        holder.subscription = self.node.create_subscription(
            msg_type, topic, holder._on_msg, qos if qos is not None else best_effort_qos())
        return holder

    def wait_for_message(self, msg_type: Any, topic: str, timeout_s: float = 10.0,
                         qos: Any = None, predicate: Callable[[Any], bool] | None = None) -> Any:
        holder = self.latest(msg_type, topic, qos)
        try:
            return holder.wait(timeout_s, predicate)
        except TimeoutError as e:
            raise TimeoutError(f"{topic}: {e}") from None
        finally:
            self.node.destroy_subscription(holder.subscription)

    def publisher(self, msg_type: Any, topic: str, qos: Any = None) -> Any:
        return self.node.create_publisher(msg_type, topic, qos if qos is not None else 10)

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
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)
        self._thread.join(timeout=5.0)


def best_effort_qos(depth: int = 10):
    """Volatile best-effort: compatible with every publisher except for latched history."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT)


def latched_qos():
    """Reliable + transient-local, depth 1: gets the last message of a latched publisher."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
