"""Child process of :class:`nvc_pin.viz.server.MeshcatServer`: Meshcat's bridge bound to one host.

Meshcat 0.3.2's ``ZMQWebSocketBridge`` binds its ZMQ socket to ``host`` but calls
``tornado.web.Application.listen(port)`` without an address, so the HTTP/WebSocket
server listens on all interfaces. :class:`LoopbackBridge` passes the address through.

This file is run by path (``python -u _bridge.py --host 127.0.0.1 --parent-pid N``) so the
child imports only meshcat and tornado. It prints ``zmq_url=...`` and ``web_url=...``,
then silences its stdout, and exits when its parent process is gone (a watchdog polls
``os.getppid()`` every 0.5 s), so even a SIGKILLed parent does not leave it behind.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys

import tornado.ioloop
from meshcat.servers.zmqserver import ZMQWebSocketBridge


class LoopbackBridge(ZMQWebSocketBridge):
    """``ZMQWebSocketBridge`` whose HTTP server listens on ``host`` only."""

    def __init__(self, host: str, port: int | None = None) -> None:
        self._listen_host = host
        super().__init__(host=host, port=port)

    def make_app(self):  # returns a tornado Application
        app = super().make_app()
        app.listen = functools.partial(app.listen, address=self._listen_host)
        return app


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=None)
    parser.add_argument("--parent-pid", type=int, required=True)
    args = parser.parse_args()
    bridge = LoopbackBridge(host=args.host, port=args.port)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}", flush=True)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())

    loop = tornado.ioloop.IOLoop.current()

    def watchdog() -> None:
        if os.getppid() != args.parent_pid:
            loop.stop()

    tornado.ioloop.PeriodicCallback(watchdog, 500).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
