"""The progress line on stderr while a model's generated step compiles, and one-line messages.

A terminal's line is redrawn every second, other streams get a line every :data:`PROGRESS_EVERY` seconds.
"""

from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager

#: seconds between two progress lines when stderr is not a terminal (a terminal's line is redrawn every second)
PROGRESS_EVERY = 8.0


class Progress:
    """The progress line on stderr: what is being compiled or waited for, and for how long.

    One line for all the builds of this process (several compilers run at the same time for
    :func:`~nvc_pin.backends.native.load_together`); redrawn every second on a terminal, else
    printed every :data:`PROGRESS_EVERY` seconds.
    """

    def __init__(self):
        self._tasks: dict[str, tuple[float, str, float | None]] = {}
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._drawn = False

    def start(self, label: str, doing: str, estimate: float | None = None) -> None:
        """Show ``doing`` (e.g. ``"compiling"``) for ``label`` (``"euler_sweeps.cpp"``) from now on,
        with ``estimate`` [s] on an idle core when it is known."""
        with self._lock:
            self._tasks[label] = (time.monotonic(), doing, estimate)
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._run, name="nvc_pin-build-progress", daemon=True)
                self._thread.start()

    def stop(self, label: str) -> None:
        """Stop showing ``label`` (the line is cleared when nothing is left)."""
        with self._lock:
            if self._tasks.pop(label, None) is not None:
                self._draw(final=not self._tasks)

    @contextmanager
    def task(self, label: str, doing: str, estimate: float | None = None):
        """:meth:`start` while the block runs, then :meth:`stop`."""
        self.start(label, doing, estimate)
        try:
            yield
        finally:
            self.stop(label)

    def _line(self) -> str:
        now = time.monotonic()
        parts = []
        for label, (start, doing, estimate) in self._tasks.items():
            about = f" (about {minutes(estimate)} on an idle core)" if estimate else ""
            parts.append(f"{doing} {label}: {now - start:.0f} s{about}")
        return "nvc_pin: " + "; ".join(parts)

    def _draw(self, final: bool = False, tick: bool = False) -> None:
        """Redraw the line on a terminal (clear it when ``final``); elsewhere print it, on a ``tick`` only."""
        tty = sys.stderr.isatty()
        if tty and self._tasks:
            sys.stderr.write("\r\033[K" + self._line())
            self._drawn = True
        elif not tty and self._tasks and tick:
            sys.stderr.write(self._line() + "\n")
        if final and tty and self._drawn:
            sys.stderr.write("\r\033[K")
            self._drawn = False
        sys.stderr.flush()

    def _run(self) -> None:
        tick = 1.0 if sys.stderr.isatty() else PROGRESS_EVERY
        while True:
            time.sleep(tick)
            with self._lock:
                if not self._tasks:
                    self._thread = None
                    return
                self._draw(tick=True)


#: the progress line of this process
progress = Progress()


def minutes(seconds: float) -> str:
    """``seconds`` [s] in words: ``"80 s"``, or ``"2 min"`` from 90 s on."""
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min"


def say(message: str) -> None:
    """One ``nvc_pin: ...`` line on stderr."""
    print(f"nvc_pin: {message}", file=sys.stderr, flush=True)
