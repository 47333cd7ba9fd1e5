"""Child process of :class:`nvc_pin.viz.server.MeshcatServer`: Meshcat's bridge bound to one host,
with the browser's controls (dat.gui sliders and buttons) wired back to Python.

Meshcat 0.3.2's ``ZMQWebSocketBridge`` binds its ZMQ socket to ``host`` but calls
``tornado.web.Application.listen(port)`` without an address, so the HTTP/WebSocket
server listens on all interfaces. :class:`LoopbackBridge` passes the address through.

It also carries the viewer's controls both ways, which meshcat's bridge does not:

- Python -> browser: the ZMQ commands ``set_control``, ``set_control_value`` and
  ``delete_control`` (three frames: type, empty path, msgpack data, like meshcat's own
  commands) are forwarded to every browser tab and remembered, so a tab opened later gets
  the controls with their current values.
- browser -> Python: a control's callback sends ``{"type": "control", "name": ..., "value": ...}``
  (``value`` absent for a button) over the page's websocket. The bridge drops names it did not
  create, updates the remembered value, shows it in the other tabs, and publishes
  ``{"name": ..., "value": ...}`` (JSON) on a ZMQ PUB socket bound to ``host``, whose address
  the ZMQ command ``events_url`` returns.

This file is run by path (``python -u _bridge.py --host 127.0.0.1 --parent-pid N``) so the
child imports only meshcat, tornado, zmq and umsgpack. It prints ``zmq_url=...`` and ``web_url=...``,
then silences its stdout, and exits when its parent process is gone (a watchdog polls
``os.getppid()`` every 0.5 s), so even a SIGKILLed parent does not leave it behind.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys

import tornado.ioloop
import tornado.web
import umsgpack
import zmq
from meshcat.servers.zmqserver import (
    VIEWER_HTML,
    VIEWER_ROOT,
    StaticFileHandlerNoCache,
    WebSocketHandler,
    ZMQWebSocketBridge,
)

#: the ZMQ commands about controls that the bridge forwards and remembers
CONTROL_COMMANDS = ("set_control", "set_control_value", "delete_control")


class BrowserSocket(WebSocketHandler):
    """A browser tab's websocket: gets the scene and the controls; its messages go to the bridge."""

    def open(self) -> None:
        super().open()  # joins the pool and receives the scene
        self.bridge.send_controls(self)

    def on_message(self, message: str | bytes) -> None:
        self.bridge.handle_browser(self, message)


class LoopbackBridge(ZMQWebSocketBridge):
    """``ZMQWebSocketBridge`` whose HTTP server listens on ``host`` only and that relays controls.

    Attributes:
        controls: name -> the latest ``set_control`` data of each live control (its ``value``
            kept current), in creation order.
        events_url: the ZMQ PUB address on which browser input is published.
    """

    def __init__(self, host: str, port: int | None = None) -> None:
        self._listen_host = host
        self.controls: dict[str, dict] = {}
        super().__init__(host=host, port=port)
        self.events_socket = self.context.socket(zmq.PUB)
        self.events_socket.setsockopt(zmq.LINGER, 0)
        events_port = self.events_socket.bind_to_random_port(f"tcp://{host}")
        self.events_url = f"tcp://{host}:{events_port}"

    def make_app(self) -> tornado.web.Application:
        app = tornado.web.Application([
            (r"/static/(.*)", StaticFileHandlerNoCache, {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML}),
            (r"/", BrowserSocket, {"bridge": self}),
        ])
        app.listen = functools.partial(app.listen, address=self._listen_host)
        return app

    # ---------------------------------------------------------------- Python -> browser
    def handle_zmq(self, frames: list) -> None:
        cmd = frames[0].decode("utf-8")
        if cmd == "events_url":
            self.zmq_socket.send(self.events_url.encode("utf-8"))
        elif cmd in CONTROL_COMMANDS:
            if len(frames) != 3:
                self.zmq_socket.send(b"error: expected 3 frames")
                return
            try:
                self.remember(umsgpack.unpackb(frames[2]))
            except (umsgpack.UnpackException, KeyError, TypeError, AttributeError) as exc:
                self.zmq_socket.send(f"error: malformed {cmd}: {exc}".encode())
                return
            self.forward_to_websockets(frames)
            self.zmq_socket.send(b"ok")
        else:
            super().handle_zmq(frames)

    def remember(self, data: dict) -> None:
        """Keep the controls' current state from a ``set_control*`` or ``delete_control`` command."""
        kind, name = data["type"], data["name"]
        if kind == "set_control":
            self.controls.pop(name, None)
            self.controls[name] = dict(data)
        elif kind == "set_control_value":
            if name in self.controls and "value" in self.controls[name]:
                self.controls[name]["value"] = data["value"]
        else:
            self.controls.pop(name, None)

    def send_controls(self, websocket: WebSocketHandler) -> None:
        for data in self.controls.values():
            websocket.write_message(umsgpack.packb(data), binary=True)

    # ---------------------------------------------------------------- browser -> Python
    def handle_browser(self, websocket: WebSocketHandler, message: str | bytes) -> None:
        """A tab's message: an image (``capture_image``'s answer) or a control's input."""
        try:
            msg = json.loads(message)
        except (TypeError, ValueError):
            print(f"ignored a browser message that is not JSON: {message[:80]!r}", file=sys.stderr)
            return
        if not isinstance(msg, dict):
            return
        if msg.get("type") == "img" and isinstance(msg.get("data"), str):
            self.send_image(msg["data"])
        elif msg.get("type") == "control":
            self.control_input(websocket, msg.get("name"), msg.get("value"))

    def control_input(self, websocket: WebSocketHandler, name: object, value: object) -> None:
        """Publish one control's input; a slider's value is also remembered and shown in the other tabs."""
        control = self.controls.get(name) if isinstance(name, str) else None
        if control is None:
            return  # not a control this bridge made
        slider = "value" in control
        if slider:
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                return
            control["value"] = float(value)
            echo = umsgpack.packb({"type": "set_control_value", "name": name, "value": float(value),
                                   "invoke_callback": False})
            for other in self.websocket_pool:
                if other is not websocket:
                    other.write_message(echo, binary=True)
        event = {"name": name, "value": float(value) if slider else None}
        self.events_socket.send(json.dumps(event).encode("utf-8"), zmq.NOBLOCK)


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
