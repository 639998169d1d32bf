"""A meshcat server that listens on one address (loopback by default).

meshcat 0.3.2's server binds its HTTP/websocket port on all interfaces (tornado's `listen(port)`
without an address). This module runs the same bridge with the address set; run it as
`python -m coop_pin.app.viewer.server --host 127.0.0.1`; `start_server` does that in a subprocess,
which ends with the process that started it (however that one ends: Ctrl-C, a signal, a crash),
from its first instant: a server whose parent is gone while it starts, or that prints no URL
within `START_TIMEOUT`, is ended too. `check_host` refuses, before anything starts, a host that
does not resolve or is not an address of this machine.
"""

from __future__ import annotations

import argparse
import atexit
import os
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from meshcat.servers.zmqserver import ZMQWebSocketBridge

from ...errors import ViewerError

LOOPBACK = "127.0.0.1"
START_TIMEOUT = 30.0  # [s]: a server that prints no URL by then is ended
RESOLVE_TIMEOUT = 3.0  # [s]: a host name that does not resolve by then is refused
_PARENT_POLL = 0.2  # [s]: how often the server looks for its parent


def check_host(host: str) -> str:
    """The IPv4 address `host` names on this machine; raises `ViewerError` (one line) otherwise.

    The name is resolved (within `RESOLVE_TIMEOUT`) and a socket is bound to each IPv4 address
    it gives, port 0, and closed at once: an address of none of this machine's interfaces
    cannot be bound. meshcat's server takes IPv4 only (its ZMQ socket has no IPv6).
    """
    if not isinstance(host, str) or not host.strip():
        raise ViewerError(f"--host {host!r}: give an address of this machine, e.g. {LOOPBACK}")
    addresses = _resolve(host)
    for address in addresses:
        try:
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
                probe.bind((address, 0))
        except OSError:
            continue
        return address
    raise ViewerError(
        f"--host {host} ({', '.join(addresses)}) is not an address of this machine (no socket "
        f"binds to it); use {LOOPBACK}, or an address of one of this machine's interfaces"
    )


def _resolve(host: str) -> list[str]:
    """The IPv4 addresses of `host`, in the resolver's order (refused after RESOLVE_TIMEOUT)."""
    pool = ThreadPoolExecutor(max_workers=1)
    lookup = pool.submit(socket.getaddrinfo, host, None, socket.AF_INET, socket.SOCK_STREAM)
    pool.shutdown(wait=False)
    try:
        found = lookup.result(timeout=RESOLVE_TIMEOUT)
    except FutureTimeout:
        raise ViewerError(
            f"--host {host} does not resolve within {RESOLVE_TIMEOUT:g} s; give an IP address "
            f"of this machine, e.g. {LOOPBACK}"
        ) from None
    except (OSError, ValueError) as e:  # gaierror; a bad name (idna, NUL)
        raise ViewerError(
            f"--host {host} does not resolve to an IPv4 address ({e}); give an address of "
            f"this machine, e.g. {LOOPBACK} (the viewer listens on IPv4 only)"
        ) from None
    return list(dict.fromkeys(str(info[4][0]) for info in found))


class BoundBridge(ZMQWebSocketBridge):
    """meshcat's ZMQ/websocket bridge with its HTTP server bound to `host` only."""

    def make_app(self):
        """The tornado application, whose `listen` binds the bridge's host."""
        app = super().make_app()
        listen = app.listen
        app.listen = lambda port, **kw: listen(port, address=self.host, **kw)
        return app


@dataclass
class ServerProcess:
    """A running server: its process and its URLs."""

    process: subprocess.Popen
    zmq_url: str
    web_url: str

    def stop(self) -> None:
        """End the server process."""
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()


def start_server(host: str = LOOPBACK, timeout: float = START_TIMEOUT) -> ServerProcess:
    """Start a bound meshcat server in a subprocess; returns once it prints its URLs.

    Raises:
        ViewerError: The host is not this machine's (`check_host`, before anything starts), or
            the server exited, or printed no URL within `timeout` s (it is then ended).
    """
    address = check_host(host)
    # -P: the working folder is not put first on the path (a coop_pin/ there is not this one);
    # this coop_pin's own folder is, in case it is importable from there only
    command = [sys.executable, "-u", "-P", "-m", "coop_pin.app.viewer.server", "--host", address]
    home = str(Path(__file__).resolve().parents[3])
    path = os.pathsep.join(filter(None, (home, os.environ.get("PYTHONPATH"))))
    env = os.environ | {"PYTHONPATH": path}
    command += ["--parent", str(os.getpid())]
    errors = tempfile.TemporaryFile()
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=errors, start_new_session=True, env=env
    )
    try:
        urls = wait_for_urls(process, timeout, errors)
    except BaseException:  # an error, Ctrl-C, a timeout: no server outlives its start
        _end(process)
        raise
    finally:
        errors.close()
    server = ServerProcess(process, urls["zmq_url"], urls["web_url"])
    atexit.register(server.stop)
    return server


def wait_for_urls(
    process: subprocess.Popen, timeout: float, errors: IO[bytes] | None = None
) -> dict[str, str]:
    """Read the server's `zmq_url=` and `web_url=` lines, waiting at most `timeout` s.

    Raises:
        ViewerError: The process exited first (with the last line of `errors`, its stderr), or
            the URLs did not come in time. The caller ends the process.
    """
    assert process.stdout is not None
    deadline = time.monotonic() + timeout
    urls: dict[str, str] = {}
    buffer = b""
    with selectors.DefaultSelector() as selector:
        selector.register(process.stdout, selectors.EVENT_READ)
        while len(urls) < 2:
            left = deadline - time.monotonic()
            if left <= 0:
                raise ViewerError(
                    f"the meshcat server printed no URL within {timeout:g} s and was ended; "
                    "try again, or export the run with --html FILE instead"
                )
            if not selector.select(min(left, 0.5)):
                continue
            chunk = os.read(process.stdout.fileno(), 4096)
            if not chunk:
                process.wait()
                raise ViewerError(
                    f"the meshcat server exited with code {process.returncode} before it "
                    f"listened{_last_line(errors)}; try --host {LOOPBACK}, or --html FILE"
                )
            buffer += chunk
            *lines, buffer = buffer.split(b"\n")
            for line in lines:
                key, _, value = line.decode(errors="replace").strip().partition("=")
                if key in ("zmq_url", "web_url"):
                    urls[key] = value
    return urls


def _last_line(errors: IO[bytes] | None) -> str:
    """': LAST LINE' of what the server wrote on stderr, or nothing."""
    if errors is None:
        return ""
    errors.seek(0)
    lines = [line.strip() for line in errors.read().decode(errors="replace").splitlines()]
    lines = [line for line in lines if line]
    return f" ({lines[-1]})" if lines else ""


def _end(process: subprocess.Popen) -> None:
    """Kill the server process (its whole session) and reap it."""
    if process.poll() is None:
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        process.wait()


def main(argv: Sequence[str] | None = None) -> int:
    """Serve meshcat on `--host` (default 127.0.0.1) and print the two URLs."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--host", default=LOOPBACK)
    parser.add_argument("--parent", type=int, help="exit when the process with this pid is gone")
    args = parser.parse_args(argv)
    if args.parent is not None:  # from the first instant, before the bridge exists
        threading.Thread(target=_exit_without, args=(args.parent,), daemon=True).start()
    bridge = BoundBridge(host=args.host)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


def _exit_without(parent: int) -> None:
    """End this process as soon as `parent` has exited (it was then handed to another)."""
    while os.getppid() == parent:
        time.sleep(_PARENT_POLL)
    os._exit(0)


if __name__ == "__main__":
    raise SystemExit(main())
