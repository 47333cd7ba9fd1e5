"""The progress line on stderr while native modules compile, and the build's one-line messages.

Each module takes one to three minutes of one core, the hybrid sweeps five or more (:data:`BUILD_SECONDS`); a terminal's line
is redrawn every second, other streams get a line every :data:`PROGRESS_EVERY` seconds.
"""

from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager

#: about how long one build takes on one core of a 2-core machine [s], for the progress lines (the
#: hybrid sweeps, with the pinned stance and the whole update: 264-520 s measured on an AMD EPYC)
BUILD_SECONDS = {"euler_sweeps": 80, "ilqr_passes": 70, "hybrid_sweeps": 360, "codegen": 130}
#: seconds between two progress lines when stderr is not a terminal (a terminal's line is redrawn every second)
PROGRESS_EVERY = 8.0


class Progress:
    """The progress line on stderr: what is being compiled or waited for, and for how long.

    One line for all the builds of this process; redrawn every second on a terminal, else
    printed every :data:`PROGRESS_EVERY` seconds. ``quiet`` (the workers of ``python -m
    nvc_pin.backends.native``, whose parent reports) prints nothing.
    """

    quiet = False

    def __init__(self):
        self._tasks: dict[str, tuple[float, str]] = {}
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._drawn = False

    @contextmanager
    def task(self, name: str, doing: str):
        """Show ``doing`` (e.g. ``"compiling"``) for module ``name`` while the block runs."""
        if self.quiet:
            yield
            return
        with self._lock:
            self._tasks[name] = (time.monotonic(), doing)
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._run, name="nvc_pin-build-progress", daemon=True)
                self._thread.start()
        try:
            yield
        finally:
            with self._lock:
                self._tasks.pop(name, None)
                self._draw(final=not self._tasks)

    def _line(self) -> str:
        now = time.monotonic()
        parts = []
        for name, (start, doing) in self._tasks.items():
            estimate = BUILD_SECONDS.get(name)
            about = f" (about {minutes(estimate)} on an idle core)" if estimate and doing == "compiling" else ""
            parts.append(f"{doing} {name}.cpp: {now - start:.0f} s{about}")
        return "nvc_pin: " + "; ".join(parts)

    def _draw(self, final: bool = False) -> None:
        tty = sys.stderr.isatty()
        if tty and self._tasks:
            sys.stderr.write("\r\033[K" + self._line())
            self._drawn = True
        elif not tty and self._tasks and not final:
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
                self._draw()


#: the progress line of this process
progress = Progress()


def minutes(seconds: float) -> str:
    """``seconds`` [s] in words: ``"80 s"``, or ``"2 min"`` from 90 s on."""
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min"


def say(message: str) -> None:
    """One ``nvc_pin: ...`` line on stderr (nothing when :attr:`Progress.quiet`)."""
    if not Progress.quiet:
        print(f"nvc_pin: {message}", file=sys.stderr, flush=True)
