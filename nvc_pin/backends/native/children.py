"""The compilers that nvc_pin runs: child processes that never outlive the call that started them.

:func:`run` starts each compiler (``g++`` for a native module, ``cc`` for a model's generated step)
as a child of this process, in the caller's process group, so that Ctrl-C in a terminal reaches
it as it reaches Python, and waits for it. When the wait ends in an exception (KeyboardInterrupt;
SIGTERM or SIGHUP, which :func:`run` turns into ``SystemExit(128 + signal)`` while it waits in the
main thread; any other), every compiler still running and the processes it started (the driver's
``cc1plus``, ``as``, ``collect2``, ``ld``) are killed and reaped, and the files they were writing are
deleted: a module is either complete in the cache or absent, and the next run compiles it anew.
A compiler's output goes to ``<target>.tmp`` and is renamed to ``<target>`` once it succeeded.
The compilers' temporary files go to a folder of their own (``TMPDIR``), removed afterwards.
"""

from __future__ import annotations

import atexit
import os
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from dataclasses import dataclass

from .progress import progress

#: seconds between two looks at the running compilers
POLL_EVERY = 0.1


@dataclass(frozen=True)
class Job:
    """One compiler call.

    Attributes:
        label: what the progress line names (``"euler_sweeps.cpp"``).
        cmd: the command; it writes ``target + ".tmp"``.
        target: the file made on success (renamed from ``target + ".tmp"``).
        estimate: about how long it takes on an idle core [s], for the progress line (or ``None``).
        timeout: the compiler is killed after this long [s] (then ``returncode`` is ``None``).
    """

    label: str
    cmd: list[str]
    target: str
    estimate: float | None = None
    timeout: float = 1200.0

    @property
    def output(self) -> str:
        """The file the compiler writes, ``target + ".tmp"``."""
        return self.target + ".tmp"


@dataclass(frozen=True)
class Finished:
    """A compiler that ended: ``returncode`` (``None``: killed at its timeout), its output ``log``
    (stdout and stderr), and how long it ran [s]."""

    job: Job
    returncode: int | None
    log: str
    seconds: float

    @property
    def ok(self) -> bool:
        return self.returncode == 0


#: the compilers running in this process (killed at exit, should a thread still wait for one)
_running: set[subprocess.Popen] = set()
_running_lock = threading.Lock()


def run(jobs: Iterable[Job], parallel: int = 1, on_done: Callable[[Finished], None] | None = None) -> list[Finished]:
    """Run the compilers ``jobs``, at most ``parallel`` at a time, and wait for all of them.

    Args:
        jobs: the compiler calls.
        parallel: how many run at the same time (>= 1).
        on_done: called with each :class:`Finished` as soon as it ends (after its rename).

    Returns:
        One :class:`Finished` per job, in the order they ended.

    Raises:
        Whatever interrupted the wait (KeyboardInterrupt, SystemExit on SIGTERM/SIGHUP), after every
        compiler still running was killed and reaped and its output deleted.
    """
    todo = list(jobs)
    done: list[Finished] = []
    running: dict[subprocess.Popen, tuple[Job, float]] = {}
    with tempfile.TemporaryDirectory(prefix="nvc_pin_build_") as scratch, _signals_exit():
        env = dict(os.environ, TMPDIR=scratch)
        try:
            while todo or running:
                while todo and len(running) < max(1, parallel):
                    job = todo.pop(0)
                    running[_start(job, env)] = (job, time.monotonic())
                    progress.start(job.label, "compiling", job.estimate)
                for proc in [p for p, (job, start) in running.items() if _ended(p, job, start)]:
                    job, start = running.pop(proc)
                    finished = _finish(proc, job, start)
                    progress.stop(job.label)
                    done.append(finished)
                    if on_done is not None:
                        on_done(finished)
                if running:
                    time.sleep(POLL_EVERY)
        finally:
            for proc, (job, _) in running.items():  # an exception: nothing may outlive this call
                kill_tree(proc)
                _forget(proc, job)
                progress.stop(job.label)
    return done


def _start(job: Job, env: dict) -> subprocess.Popen:
    """The compiler of ``job`` started in this process group, its output to a temporary file."""
    log = tempfile.TemporaryFile(mode="w+", encoding="utf-8", errors="replace")
    proc = subprocess.Popen(job.cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env)
    proc.nvc_log = log  # type: ignore[attr-defined]
    with _running_lock:
        _running.add(proc)
    return proc


def _ended(proc: subprocess.Popen, job: Job, start: float) -> bool:
    """Whether ``proc`` exited (or was killed now because it ran past its timeout)."""
    if proc.poll() is not None:
        return True
    if time.monotonic() - start > job.timeout:
        kill_tree(proc)
        proc.nvc_timed_out = True  # type: ignore[attr-defined]
        return True
    return False


def _finish(proc: subprocess.Popen, job: Job, start: float) -> Finished:
    log = proc.nvc_log  # type: ignore[attr-defined]
    log.seek(0)
    text = log.read()
    code = None if getattr(proc, "nvc_timed_out", False) else proc.returncode
    if code is None:
        text += f"\nkilled after {job.timeout:.0f} s (the timeout)"
    if code == 0:
        os.replace(job.output, job.target)
    _forget(proc, job)
    return Finished(job, code, text, time.monotonic() - start)


def _forget(proc: subprocess.Popen, job: Job) -> None:
    """Close the log of ``proc``, delete an output that was not renamed, drop it from the registry."""
    proc.nvc_log.close()  # type: ignore[attr-defined]
    if os.path.exists(job.output):
        os.remove(job.output)
    with _running_lock:
        _running.discard(proc)


def descendants(pid: int) -> list[int]:
    """The processes that ``pid`` started, and theirs (read from ``/proc``; empty without it)."""
    children: dict[int, list[int]] = {}
    try:
        entries = [e for e in os.listdir("/proc") if e.isdigit()]
    except OSError:
        return []
    for entry in entries:
        try:
            with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as fh:
                ppid = int(fh.read().rpartition(")")[2].split()[1])
        except (OSError, ValueError, IndexError):
            continue  # ended meanwhile
        children.setdefault(ppid, []).append(int(entry))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def kill_tree(proc: subprocess.Popen) -> None:
    """Kill ``proc`` and every process it started, and reap ``proc``.

    Each process of the tree is stopped first (SIGSTOP: it starts no other), until a look at
    ``/proc`` finds no new one; then all are killed (SIGKILL). The orphaned descendants are reaped
    by the system's init.
    """
    if proc.poll() is not None:
        return
    stopped: list[int] = []
    while new := [p for p in [proc.pid, *descendants(proc.pid)] if p not in stopped]:
        for pid in new:
            _signal(pid, signal.SIGSTOP)
        stopped += new
    for pid in stopped:
        _signal(pid, signal.SIGKILL)
    proc.wait()


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


@contextmanager
def _signals_exit():
    """While the block runs in the main thread, SIGTERM and SIGHUP left at their default (which
    would end Python at once, its compilers still running) raise ``SystemExit(128 + signal)``."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    changed = {}
    for sig in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(sig) is signal.SIG_DFL:
            changed[sig] = signal.signal(sig, _raise_exit)
    try:
        yield
    finally:
        for sig, previous in changed.items():
            signal.signal(sig, previous)


def _raise_exit(signum, frame):
    raise SystemExit(128 + signum)


@atexit.register
def _kill_at_exit() -> None:
    """A compiler that a thread still waits for when Python exits is killed, not left running."""
    with _running_lock:
        procs = list(_running)
    for proc in procs:
        kill_tree(proc)
