"""A Meshcat server bound to loopback whose process never outlives the Python run.

``meshcat.Visualizer()`` starts ``meshcat.servers.zmqserver``, whose HTTP server listens
on every interface (0.0.0.0:7000) and which is left running when Python is killed by a
signal. :class:`MeshcatServer` instead starts ``_bridge.py`` (the same bridge, HTTP bound
to ``host``, default ``127.0.0.1``) in its own process group and kills that group

- when the ``with`` block exits, normally or by an exception (KeyboardInterrupt included);
- at interpreter exit (``atexit``);
- on SIGTERM and SIGHUP (a handler kills the servers, then defers to the previous
  handler, or exits with status ``128 + signal``);
- and if the parent dies anyway (SIGKILL), the child's watchdog stops it within ~0.5 s.

Example:
    >>> with MeshcatServer() as (viewer, url):  # doctest: +SKIP
    ...     viewer["box"].set_object(meshcat.geometry.Box([0.1, 0.1, 0.1]))
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import selectors
import signal
import subprocess
import sys
import threading
import time
from typing import NamedTuple

import meshcat
import zmq

from ..exceptions import VisualizationError

_BRIDGE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_bridge.py")

#: pid -> process of every server this Python process started and has not stopped yet.
_LIVE: dict[int, subprocess.Popen] = {}
_HANDLERS_INSTALLED = False
_ATEXIT_INSTALLED = False
_PREVIOUS: dict[int, object] = {}


class ServerHandle(NamedTuple):
    """What ``with MeshcatServer() as handle`` gives: unpack as ``(viewer, url)``."""

    viewer: meshcat.Visualizer
    url: str


def _kill(proc: subprocess.Popen) -> None:
    """SIGKILL the server's process group and reap it."""
    _LIVE.pop(proc.pid, None)
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=5.0)
    if proc.stdout is not None:
        proc.stdout.close()


def kill_all_servers() -> None:
    """Stop every Meshcat server started by this process (also run at exit)."""
    for proc in list(_LIVE.values()):
        _kill(proc)


def _on_signal(signum: int, frame: object) -> None:
    kill_all_servers()
    previous = _PREVIOUS.get(signum, signal.SIG_DFL)
    if callable(previous):
        previous(signum, frame)
    elif previous != signal.SIG_IGN:
        raise SystemExit(128 + signum)


def _install_handlers() -> None:
    """Once per process: ``atexit`` cleanup, and SIGTERM/SIGHUP handlers from the main thread."""
    global _HANDLERS_INSTALLED, _ATEXIT_INSTALLED
    if not _ATEXIT_INSTALLED:
        atexit.register(kill_all_servers)
        _ATEXIT_INSTALLED = True
    if not _HANDLERS_INSTALLED and threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGTERM, signal.SIGHUP):
            _PREVIOUS[sig] = signal.getsignal(sig)
            signal.signal(sig, _on_signal)
        _HANDLERS_INSTALLED = True
    # from another thread only atexit and the child's watchdog protect us; retry later


class MeshcatServer:
    """Context manager: a private Meshcat server and a :class:`meshcat.Visualizer` on it.

    Args:
        host: interface the HTTP/WebSocket and ZMQ sockets bind to; keep the default
            ``"127.0.0.1"`` unless the viewer must be reachable from other machines.
        port: HTTP port; default the first free one from 7000.
        timeout: how long to wait for the server to report its URLs [s].
        verbose: print the viewer URL and let the server's log reach stderr.

    Attributes:
        viewer: the connected visualizer (``None`` outside the ``with`` block).
        url: the web URL, e.g. ``http://127.0.0.1:7001/static/``.
        zmq_url: the ZMQ URL the visualizer talks to.
        pid: the server's process id (also its process-group id).
    """

    def __init__(self, host: str = "127.0.0.1", port: int | None = None, timeout: float = 20.0,
                 verbose: bool = False) -> None:
        self.host = host
        self.port = port
        self.timeout = timeout
        self.verbose = verbose
        self.viewer: meshcat.Visualizer | None = None
        self.url = ""
        self.zmq_url = ""
        self.pid: int | None = None
        self._proc: subprocess.Popen | None = None

    def start(self) -> ServerHandle:
        """Start the server and connect a visualizer; :meth:`stop` undoes it."""
        if self._proc is not None:
            raise VisualizationError("this MeshcatServer is already running; use a new one")
        _install_handlers()
        args = [sys.executable, "-u", _BRIDGE, "--host", self.host, "--parent-pid", str(os.getpid())]
        if self.port is not None:
            args += ["--port", str(self.port)]
        self._proc = subprocess.Popen(
            args, stdout=subprocess.PIPE, stderr=None if self.verbose else subprocess.DEVNULL,
            stdin=subprocess.DEVNULL, start_new_session=True,
        )
        self.pid = self._proc.pid
        _LIVE[self.pid] = self._proc
        try:
            self.zmq_url, self.url = self._read_urls()
            quiet = contextlib.nullcontext() if self.verbose else contextlib.redirect_stdout(io.StringIO())
            with quiet:  # meshcat prints the URL unconditionally
                self.viewer = meshcat.Visualizer(zmq_url=self.zmq_url)
            self.viewer.window.zmq_socket.setsockopt(zmq.LINGER, 0)
        except BaseException:
            self.stop()
            raise
        return ServerHandle(self.viewer, self.url)

    def _read_urls(self) -> tuple[str, str]:
        assert self._proc is not None and self._proc.stdout is not None
        found: dict[str, str] = {}
        buf = b""
        deadline = time.monotonic() + self.timeout
        with selectors.DefaultSelector() as sel:
            sel.register(self._proc.stdout, selectors.EVENT_READ)
            while len(found) < 2:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise VisualizationError(f"the Meshcat server did not report its URLs within {self.timeout} s")
                if not sel.select(timeout=left):
                    continue
                chunk = os.read(self._proc.stdout.fileno(), 4096)
                if not chunk:
                    raise VisualizationError(
                        f"the Meshcat server exited with code {self._proc.wait()} before reporting its URLs; "
                        "rerun with verbose=True to see its log"
                    )
                buf += chunk
                *lines, buf = buf.split(b"\n")
                for line in lines:
                    key, _, value = line.decode("utf-8", "replace").strip().partition("=")
                    if key in ("zmq_url", "web_url"):
                        found[key] = value
        if self.verbose:
            print(f"Meshcat viewer: {found['web_url']}")
        return found["zmq_url"], found["web_url"]

    def stop(self) -> None:
        """Close the visualizer's socket and kill the server's process group."""
        if self.viewer is not None:
            with contextlib.suppress(Exception):
                self.viewer.window.zmq_socket.close(linger=0)
            self.viewer = None
        if self._proc is not None:
            _kill(self._proc)
            self._proc = None

    def __enter__(self) -> ServerHandle:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
