"""Sliders and buttons in the Meshcat page (its dat.gui panel), and what the browser sends back.

Meshcat's viewer (0.3.2) draws a control for the command ``set_control`` ``{name, callback,
value, min, max, step}``: a slider when ``value`` is given, a button when it is absent. The
``callback`` is JavaScript text that the page ``eval``\\ s inside ``Viewer.set_control``; the
arrow functions made here therefore see the viewer as ``this`` and send the input over its
websocket, ``{"type": "control", "name": name, "value": value}`` (no ``value`` for a button).

meshcat-python has no such command, and its bridge forwards neither the command nor the
answer. :class:`nvc_pin.viz.MeshcatServer`'s bridge (``_bridge.py``) does both, and publishes
each input on a ZMQ PUB socket; :class:`ControlPanel` subscribes to it and hands the inputs
over without blocking (:meth:`ControlPanel.poll`).

Example:
    >>> with MeshcatServer() as (viewer, url):  # doctest: +SKIP
    ...     panel = ControlPanel(viewer)
    ...     panel.add(Slider("gain", 1.0, 0.0, 2.0, 0.01))
    ...     for event in panel.poll():  # each control step
    ...         print(event.name, event.value)
"""

from __future__ import annotations

import json
import math
import numbers
import threading
from dataclasses import dataclass
from typing import NamedTuple

import meshcat
import umsgpack
import zmq

from ..exceptions import InvalidParameter, VisualizationError

#: the browser -> bridge message a slider's callback sends
_SLIDER_JS = ("(value) => {{ const c = this.connection; if (c && c.readyState === 1) "
              "c.send(JSON.stringify({{type: 'control', name: {name}, value: value}})); }}")
#: the same for a button (no value)
_BUTTON_JS = ("() => {{ const c = this.connection; if (c && c.readyState === 1) "
              "c.send(JSON.stringify({{type: 'control', name: {name}}})); }}")


def _check_name(name: object) -> str:
    if not isinstance(name, str) or not name.strip():
        raise InvalidParameter("control name", name, "a non-empty string")
    return name


@dataclass(frozen=True)
class Slider:
    """A dat.gui number slider ``min <= value <= max`` in steps of ``step`` (all in the control's unit).

    Raises:
        InvalidParameter: an empty name, a non-finite number, ``min >= max``, ``step <= 0`` or a
            ``value`` outside ``[min, max]``.
    """

    name: str
    value: float
    min: float
    max: float
    step: float

    def __post_init__(self) -> None:
        _check_name(self.name)
        for key in ("value", "min", "max", "step"):
            v = getattr(self, key)
            if not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise InvalidParameter(f"slider {self.name!r} {key}", v, "a finite number")
        if not self.min < self.max:
            raise InvalidParameter(f"slider {self.name!r} range", (self.min, self.max), "min < max")
        if self.step <= 0:
            raise InvalidParameter(f"slider {self.name!r} step", self.step, "a positive step")
        if not self.min <= self.value <= self.max:
            raise InvalidParameter(f"slider {self.name!r} value", self.value, f"in [{self.min}, {self.max}]")

    def lower(self) -> dict:
        """The ``set_control`` command (meshcat's ``window.send`` packs it with msgpack)."""
        return {"type": "set_control", "path": "", "name": self.name,
                "callback": _SLIDER_JS.format(name=json.dumps(self.name)),
                "value": float(self.value), "min": float(self.min), "max": float(self.max),
                "step": float(self.step)}


@dataclass(frozen=True)
class Button:
    """A dat.gui button; each press arrives as a :class:`ControlEvent` with ``value=None``."""

    name: str

    def __post_init__(self) -> None:
        _check_name(self.name)

    def lower(self) -> dict:
        """The ``set_control`` command without ``value``, which the page draws as a button."""
        return {"type": "set_control", "path": "", "name": self.name,
                "callback": _BUTTON_JS.format(name=json.dumps(self.name))}


@dataclass(frozen=True)
class SetControlValue:
    """Move a slider in the page; ``invoke_callback`` also sends the value back as browser input."""

    name: str
    value: float
    invoke_callback: bool = False

    def lower(self) -> dict:
        return {"type": "set_control_value", "path": "", "name": self.name, "value": float(self.value),
                "invoke_callback": bool(self.invoke_callback)}


@dataclass(frozen=True)
class DeleteControl:
    """Remove a control from the page."""

    name: str

    def lower(self) -> dict:
        return {"type": "delete_control", "path": "", "name": self.name}


class ControlEvent(NamedTuple):
    """One input from the browser: a slider's new value (its unit), or ``None`` for a button press."""

    name: str
    value: float | None


def _viewer_of(server: object) -> meshcat.Visualizer:
    """The visualizer of a :class:`MeshcatServer`, its ``(viewer, url)`` handle, or a visualizer."""
    viewer = getattr(server, "viewer", server)
    if not isinstance(viewer, meshcat.Visualizer):
        raise VisualizationError(
            f"expected a running MeshcatServer, its (viewer, url) handle or a meshcat.Visualizer; got {server!r}")
    return viewer


def send_command(viewer: meshcat.Visualizer, command: object, timeout: float = 5.0) -> None:
    """Send a command (anything with ``lower()`` giving its dict) the way meshcat's ``window.send``
    does (frames: type, path, msgpack data), but raise instead of hanging or ignoring an error.

    Raises:
        VisualizationError: no answer within ``timeout`` [s], or the server answered an error.
    """
    data = command.lower()
    sock = viewer.window.zmq_socket
    sock.send_multipart([data["type"].encode("utf-8"), data.get("path", "").encode("utf-8"), umsgpack.packb(data)])
    if not sock.poll(int(timeout * 1000)):
        raise VisualizationError(f"the Meshcat server did not answer {data['type']!r} within {timeout} s")
    answer = sock.recv()
    if answer != b"ok":
        raise VisualizationError(
            f"the Meshcat server refused {data['type']!r}: {answer.decode('utf-8', 'replace')!r}; "
            "controls need nvc_pin.viz.MeshcatServer's bridge")


def request_events_url(viewer: meshcat.Visualizer, timeout: float = 5.0) -> str:
    """Ask the viewer's bridge where it publishes browser input (the ZMQ command ``events_url``).

    Raises:
        VisualizationError: the server does not answer within ``timeout`` [s], or is not
            nvc_pin's bridge (meshcat's own server answers "unrecognized command").
    """
    sock = viewer.window.zmq_socket
    sock.send(b"events_url")
    if not sock.poll(int(timeout * 1000)):
        raise VisualizationError(f"the Meshcat server did not answer within {timeout} s; is it running?")
    answer = sock.recv().decode("utf-8", "replace")
    if not answer.startswith("tcp://"):
        raise VisualizationError(
            f"this Meshcat server does not relay browser input (it answered {answer!r}); "
            "start it with nvc_pin.viz.MeshcatServer")
    return answer


class ControlPanel:
    """The controls added to one viewer, and the browser's input to them.

    Args:
        server: a running :class:`~nvc_pin.viz.MeshcatServer`, its ``(viewer, url)`` handle, or
            the visualizer connected to one.
        timeout: how long to wait for the server to answer [s].

    :meth:`add`, :meth:`set_value` and :meth:`remove` send through the visualizer's socket: call
    them from the thread that draws. :meth:`poll` may be called from any thread; it never blocks.
    """

    def __init__(self, server: object, timeout: float = 5.0) -> None:
        self.viewer = _viewer_of(server)
        self.timeout = float(timeout)
        self.events_url = request_events_url(self.viewer, timeout)
        self.names: list[str] = []
        self._lock = threading.Lock()
        self._socket = zmq.Context.instance().socket(zmq.SUB)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.setsockopt(zmq.SUBSCRIBE, b"")
        self._socket.connect(self.events_url)

    def add(self, control: Slider | Button) -> None:
        """Draw ``control`` in the page (replacing one of the same name)."""
        send_command(self.viewer, control, self.timeout)
        if control.name not in self.names:
            self.names.append(control.name)

    def set_value(self, name: str, value: float, invoke_callback: bool = False) -> None:
        """Move slider ``name`` in the page (and in tabs opened later) to ``value``."""
        if name not in self.names:
            raise InvalidParameter("control name", name, f"one of {self.names}")
        send_command(self.viewer, SetControlValue(name, value, invoke_callback), self.timeout)

    def remove(self, name: str) -> None:
        """Delete control ``name`` from the page."""
        if name in self.names:
            send_command(self.viewer, DeleteControl(name), self.timeout)
            self.names.remove(name)

    def poll(self) -> list[ControlEvent]:
        """Every input that arrived since the last call, oldest first; ``[]`` at once if none."""
        events = []
        with self._lock:
            if self._socket.closed:
                return events
            while True:
                try:
                    raw = self._socket.recv(zmq.NOBLOCK)
                except zmq.Again:
                    break
                try:
                    msg = json.loads(raw)
                    value = None if msg["value"] is None else float(msg["value"])
                    events.append(ControlEvent(str(msg["name"]), value))
                except (ValueError, KeyError, TypeError):
                    continue
        return events

    def close(self, remove: bool = True) -> None:
        """Stop listening; with ``remove``, also delete the controls from the page (if it still runs)."""
        if remove and not self.viewer.window.zmq_socket.closed:
            for name in list(self.names):
                try:
                    self.remove(name)
                except (zmq.ZMQError, VisualizationError):
                    break  # the server is gone: nothing left to delete
        with self._lock:
            self._socket.close(linger=0)

    def __enter__(self) -> ControlPanel:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
