"""Nodes as OS processes: each in its own session and process group, logged, stopped whole.

The seed lost days to orphaned nodes that kept publishing old code's output; everything
here stops the whole group and can prove that nothing is left (`group_members`).
"""

from __future__ import annotations

import fcntl
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]


def claim_domain_id(lock_dir: Path = Path("/tmp"), domain: int | None = None) -> tuple[int, Any]:
    """A ROS_DOMAIN_ID no other test session on this machine holds (flock on a file).

    Domains 100..199 stay clear of the default 0 and of env.sh's 42; `domain` asks for one
    in particular (0..232), and raises when another session holds it. The returned file
    object must stay open for as long as the domain is in use.
    """
    if domain is not None and not 0 <= domain <= 232:
        raise ValueError(f"ROS_DOMAIN_ID must be in 0..232, got {domain}")
    ids = [domain] if domain is not None else random.sample(range(100, 200), 100)
    for domain in ids:
        f = open(lock_dir / f"graspnet_ros_domain_{domain}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return domain, f
        except OSError:
            f.close()
    raise RuntimeError(f"ROS_DOMAIN_ID {ids[0]} is held by another run on this machine"
                       if len(ids) == 1 else "no free ROS_DOMAIN_ID in 100..199")


def ros_environment(domain_id: int, discovery: str = "LOCALHOST") -> dict[str, str]:
    """What a node process needs: the venv's ament prefix, the RMW, a private domain.

    Discovery stays on this machine unless `discovery` is SUBNET (an RViz on the network)."""
    env = {
        "ROS_DOMAIN_ID": str(domain_id),
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": discovery,
        "PYTHONUNBUFFERED": "1",
        "FASTRTPS_DEFAULT_PROFILES_FILE": os.environ.get(
            "FASTRTPS_DEFAULT_PROFILES_FILE", str(REPO_ROOT / "config" / "fastdds.xml")),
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

    def start(self) -> NodeProcess:
        self._log = open(self.log_path, "wb")
        command = [*_die_with_parent(os.getpid()), sys.executable, *self.argv]
        self.proc = subprocess.Popen(
            command, cwd=REPO_ROOT, env=self.env, stdout=self._log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True)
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


def start_module(name: str, argv: list[str], log_dir: Path) -> NodeProcess:
    """`python -m <argv>` started as node `name`, logged to log_dir/<name>.log, in this
    process's environment."""
    return NodeProcess(name, ["-m", *argv], log_dir / f"{name}.log", dict(os.environ)).start()


# Exit status of a node whose launcher was gone before the parent-death signal was set.
ORPHANED_AT_START = 97

# Run by /bin/sh after setpriv: $0 is the launcher's pid, "$@" the node's command.
_PARENT_CHECK = ('[ "$PPID" = "$0" ] || { echo "launcher $0 exited before this node started;'
                 f' not starting it" >&2; exit {ORPHANED_AT_START}; }}; exec "$@"')


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time a process has used so far [s]; None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError):
        return None


def _die_with_parent(launcher_pid: int) -> list[str]:
    """A command prefix that kills the node if its launcher dies without stopping it.

    A crashed test run or demo would otherwise leave its nodes publishing forever into
    later runs under the same topics. setpriv (util-linux) sets the parent-death signal, then execs a shell
    that execs the node. The signal only covers a parent that dies after it was set, so the
    shell first checks that its parent is still launcher_pid: a launcher killed in the
    milliseconds between fork and prctl leaves the node reparented, and it exits instead.
    """
    setpriv = shutil.which("setpriv")
    if not setpriv:
        return []
    return [setpriv, "--pdeathsig", "KILL", "--", "/bin/sh", "-c", _PARENT_CHECK, str(launcher_pid)]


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


def wait_log(node: NodeProcess, pattern: str, timeout_s: float = 30.0,
             action: Callable[[], None] | None = None) -> str:
    """The first line of the node's log matching `pattern`, waiting up to timeout_s for it
    (a node's log reaches its file a little after the node acted), calling action() every
    0.5 s meanwhile; AssertionError with the log's tail when none comes or the node exits."""
    rx = re.compile(pattern)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if action is not None:
            action()
        for line in node.log_path.read_text(errors="replace").splitlines():
            if rx.search(line):
                return line
        assert node.running(), f"node '{node.name}' exited:\n{node.log_tail()}"
        time.sleep(0.5)
    raise AssertionError(f"no log line of '{node.name}' matching {pattern!r}:\n{node.log_tail(30)}")
