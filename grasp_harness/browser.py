"""A real headless Chromium (Debian's, software GL) that opens a page and takes screenshots.

Driven through the DevTools protocol over its local websocket, so a screenshot is taken
when the caller decides (after the page has received what it waits for), not after a
fixed load budget. Only loopback addresses are opened.
"""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

from websockets.sync.client import connect

from grasp_harness.processes import group_members, wait_until

CHROMIUM = "chromium"
DEVTOOLS_LINE = re.compile(r"DevTools listening on (ws://\S+)")


def chromium_path() -> str | None:
    return shutil.which(CHROMIUM)


class HeadlessBrowser:
    """One Chromium process in its own process group with one page; stop() ends it."""

    def __init__(self, width: int = 1280, height: int = 800, start_timeout_s: float = 30.0):
        exe = chromium_path()
        if exe is None:
            raise RuntimeError("chromium is not installed (scripts/setup.sh installs Debian's)")
        self.profile = tempfile.mkdtemp(prefix="graspnet_ros_chromium_")
        self.proc = subprocess.Popen(
            [exe, "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             "--remote-debugging-port=0", "--remote-debugging-address=127.0.0.1", f"--user-data-dir={self.profile}",
             f"--window-size={width},{height}", "--no-first-run", "--disable-extensions", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
            # HOME in the profile: the crash handlers chromium detaches into sessions of their
            # own then name the profile in their command line, so stop() finds them too
            env=dict(os.environ, HOME=self.profile))
        self.pgid = self.proc.pid
        self.http = self._devtools_http(start_timeout_s)
        self.ws = None
        self._id = 0

    def _devtools_http(self, timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            line = self.proc.stderr.readline()
            if not line and self.proc.poll() is not None:
                break
            m = DEVTOOLS_LINE.search(line)
            if m:
                return "http://" + m.group(1).split("/")[2]
        self.stop()
        raise RuntimeError(f"chromium did not open its DevTools port within {timeout_s:.0f} s")

    def open(self, url: str) -> None:
        """Opens url in a new page (loopback only) and attaches to it."""
        if not re.match(r"^http://(127\.\d+\.\d+\.\d+|localhost)(:\d+)?/", url):
            raise ValueError(f"only loopback pages are opened here, not {url}")
        req = urllib.request.Request(f"{self.http}/json/new?{url}", method="PUT")
        with urllib.request.urlopen(req, timeout=10) as r:
            target = json.loads(r.read())
        self.ws = connect(target["webSocketDebuggerUrl"], max_size=None, open_timeout=10)
        self.call("Page.enable")

    def call(self, method: str, **params) -> dict:
        """One DevTools command; its result (events in between are skipped)."""
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            reply = json.loads(self.ws.recv(timeout=60))
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def evaluate(self, expression: str):
        """The value of a JavaScript expression in the page."""
        return self.call("Runtime.evaluate", expression=expression, returnByValue=True)["result"].get("value")

    def screenshot(self, path: Path) -> Path:
        data = self.call("Page.captureScreenshot", format="png")["data"]
        path = Path(path)
        path.write_bytes(base64.b64decode(data))
        return path

    def processes(self) -> list[int]:
        """Live processes of this browser: its process group and the crash handlers it detached."""
        found = set(group_members(self.pgid))
        for entry in Path("/proc").iterdir():
            try:
                if entry.name.isdigit() and self.profile.encode() in (entry / "cmdline").read_bytes():
                    found.add(int(entry.name))
            except OSError:
                continue
        return sorted(found)

    def stop(self) -> list[int]:
        """Ends the browser's whole process group and its crash handlers; returns any pid left."""
        if self.ws is not None:
            try:
                self.ws.close()
            except Exception:  # the browser may already be gone
                pass
            self.ws = None
        for sig in (signal.SIGTERM, signal.SIGKILL):
            for pid in self.processes():
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass
            if wait_until(lambda: not self.processes(), timeout_s=5.0):
                break
        self.proc.wait(timeout=5)
        left = self.processes()
        shutil.rmtree(self.profile, ignore_errors=True)
        return left
