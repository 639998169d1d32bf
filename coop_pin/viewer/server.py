"""A meshcat server that listens on one address (loopback by default).

meshcat 0.3.2's server binds its HTTP/websocket port on all interfaces (tornado's `listen(port)`
without an address). This module runs the same bridge with the address set; run it as
`python -m coop_pin.viewer.server --host 127.0.0.1`; `start_server` does that in a subprocess,
which ends with the process that started it (however that one ends: Ctrl-C, a signal, a crash).
"""

from __future__ import annotations

import argparse
import atexit
import os
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import tornado.ioloop
from meshcat.servers.zmqserver import ZMQWebSocketBridge

LOOPBACK = "127.0.0.1"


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


def start_server(host: str = LOOPBACK) -> ServerProcess:
    """Start a bound meshcat server in a subprocess; returns once it prints its URLs."""
    command = [sys.executable, "-u", "-m", "coop_pin.viewer.server", "--host", host]
    command += ["--parent", str(os.getpid())]
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, start_new_session=True
    )
    urls: dict[str, str] = {}
    assert process.stdout is not None
    while len(urls) < 2:
        line = process.stdout.readline().decode().strip()
        if not line and process.poll() is not None:
            raise RuntimeError(f"the meshcat server exited with code {process.returncode}")
        key, _, value = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    server = ServerProcess(process, urls["zmq_url"], urls["web_url"])
    atexit.register(server.stop)
    return server


def main(argv: Sequence[str] | None = None) -> int:
    """Serve meshcat on `--host` (default 127.0.0.1) and print the two URLs."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--host", default=LOOPBACK)
    parser.add_argument("--parent", type=int, help="stop when the process with this pid is gone")
    args = parser.parse_args(argv)
    bridge = BoundBridge(host=args.host)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    if args.parent is not None:
        tornado.ioloop.PeriodicCallback(lambda: _stop_without(args.parent), 500).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


def _stop_without(parent: int) -> None:
    """Stop serving once `parent` has exited (this process was then handed to another)."""
    if os.getppid() != parent:
        tornado.ioloop.IOLoop.current().stop()


if __name__ == "__main__":
    raise SystemExit(main())
