"""Headless Chromium for the viewer tests: screenshots, DOM dumps, and a DevTools session.

`DevToolsPage` drives one tab over Chromium's DevTools pipe (`--remote-debugging-pipe`: file
descriptors 3 and 4, no port): it records every URL the page requests (Network domain),
evaluates expressions, dispatches mouse events and lets virtual time pass.
"""

import fcntl
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
    "--hide-scrollbars", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--no-first-run", "--window-size=1280,720",
]  # fmt: skip


def chromium() -> str:
    path = shutil.which("chromium")
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs it with apt-get)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    return path


def run(url: str, budget_ms: int, tmp: Path, *mode: str) -> subprocess.CompletedProcess:
    """Chromium on `url` for `budget_ms` of virtual time, in `mode` (--screenshot=, --dump-dom).

    A run takes ~5 s here; under load headless Chromium has been seen to never reach its
    virtual-time budget, so a run that takes over 90 s is ended and tried once more.
    """
    for attempt in (1, 2):
        profile = tmp / f"profile_{len(list(tmp.glob('profile_*')))}"
        try:
            return subprocess.run(
                [chromium(), *FLAGS, f"--user-data-dir={profile}",
                 f"--virtual-time-budget={budget_ms}", *mode, url],
                check=True, capture_output=True, timeout=90, text=True,
            )  # fmt: skip
        except subprocess.TimeoutExpired:
            if attempt == 2:
                raise
    raise AssertionError("unreachable")


class DevToolsPage:
    """One tab of a headless Chromium, driven over the DevTools pipe."""

    def __init__(self, tmp: Path):
        to_browser, self._write = os.pipe()
        self._read, from_browser = os.pipe()

        def descriptors():  # in the child: the pipe ends as fds 3 and 4, whatever those were
            high = [fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (to_browser, from_browser)]
            os.dup2(high[0], 3)
            os.dup2(high[1], 4)

        self.process = subprocess.Popen(
            [chromium(), *FLAGS, f"--user-data-dir={tmp / 'devtools'}", "--remote-debugging-pipe"],
            preexec_fn=descriptors, pass_fds=(3, 4),  # kept open after `descriptors`
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        os.close(to_browser)
        os.close(from_browser)
        self._buffer, self._next, self.requests = b"", 0, []
        target = self._call("Target.createTarget", {"url": "about:blank"})["targetId"]
        attached = self._call("Target.attachToTarget", {"targetId": target, "flatten": True})
        self.session = attached["sessionId"]
        self.call("Network.enable")
        self.call("Page.enable")

    def _call(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._next += 1
        message = {"id": self._next, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self._write, json.dumps(message).encode() + b"\0")
        while True:
            reply = self._message()
            if reply.get("id") == self._next:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def _message(self) -> dict:
        while b"\0" not in self._buffer:
            chunk = os.read(self._read, 1 << 16)
            if not chunk:
                raise RuntimeError("chromium closed its DevTools pipe")
            self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        message = json.loads(raw)
        if message.get("method") == "Network.requestWillBeSent":
            self.requests.append(message["params"]["request"]["url"])
        return message

    def call(self, method: str, params: dict | None = None) -> dict:
        return self._call(method, params, self.session)

    def open(self, url: str, ready: str, timeout: float = 60.0) -> None:
        """Navigate to `url` and wait until the expression `ready` is true."""
        self.call("Page.navigate", {"url": url})
        deadline = time.monotonic() + timeout
        while not self.evaluate(ready):
            assert time.monotonic() < deadline, f"{url}: not ready ({ready}) in {timeout} s"
            time.sleep(0.1)

    def advance(self, budget_ms: int) -> None:
        """Let `budget_ms` of virtual time pass (the page's clocks and animation frames), then
        hold it."""
        self.call("Emulation.setVirtualTimePolicy", {"policy": "advance", "budget": budget_ms})
        while self._message().get("method") != "Emulation.virtualTimeBudgetExpired":
            pass

    def evaluate(self, expression: str):
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True})
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def click(self, x: float, y: float) -> None:
        for kind in ("mousePressed", "mouseReleased"):
            self.call(
                "Input.dispatchMouseEvent",
                {"type": kind, "x": x, "y": y, "button": "left", "buttons": 1, "clickCount": 1},
            )

    def drag(self, start: tuple[float, float], end: tuple[float, float]) -> None:
        """Press the left button at `start`, move to `end` in 5 steps holding it, release."""
        events = [("mousePressed", start)]
        events += [
            ("mouseMoved", tuple(a + (b - a) * i / 5 for a, b in zip(start, end, strict=True)))
            for i in range(1, 6)
        ]
        events.append(("mouseReleased", end))
        for kind, (x, y) in events:
            self.call(
                "Input.dispatchMouseEvent",
                {"type": kind, "x": x, "y": y, "button": "left", "buttons": 1, "clickCount": 1},
            )

    def close(self) -> None:
        self.process.kill()
        self.process.wait()
        os.close(self._write)
        os.close(self._read)
