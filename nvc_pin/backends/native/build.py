"""A module's compiled file, compiled now, in the foreground, when the cache does not hold it.

:func:`built` is one module's file; :func:`build_missing` compiles several at the same time (one
compiler each, :mod:`.children`: children of this process, killed on Ctrl-C, SIGTERM or any
exception, so that no half-written module is left). One build of a module at a time across
processes: a lock file beside the target (an ``flock``, which the system drops when its process
ends, so that an interrupted build leaves no stale lock); a build that another process has started
is waited for, and compiled here if that process ended without it. A failed build is reported once
per process and not retried in it.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
import warnings
from contextlib import ExitStack
from functools import cache

from . import children
from .cache_paths import paths, try_lock
from .errors import MissingToolchain, NativeBuildError
from .progress import BUILD_SECONDS, minutes, progress, say
from .toolchain import compile_command, find_prefix, missing_toolchain

#: the values of ``NVC_PIN_BUILD`` (kept for compatibility; every module compiles in the foreground)
BUILD_VALUES = ("wait",)

#: why a module of this process did not build (not retried)
_failed: dict[str, Exception] = {}


@cache
def check_build_setting() -> None:
    """Warn once when ``NVC_PIN_BUILD`` is set to a value other than :data:`BUILD_VALUES`."""
    value = os.environ.get("NVC_PIN_BUILD")
    if value is None or value in BUILD_VALUES:
        return
    what = "no longer exists" if value == "background" else "is not a valid value"
    warnings.warn(f"NVC_PIN_BUILD={value!r} {what} (valid: {', '.join(map(repr, BUILD_VALUES))}, or unset; "
                  "every native module is compiled in the foreground when first needed)", UserWarning, stacklevel=2)


def built(name: str) -> str:
    """The path of the compiled ``name``, compiled now when the cache does not hold it.

    Raises:
        MissingToolchain: it is not cached and cannot be compiled here.
        NativeBuildError: the compiler failed (now or earlier in this process).
    """
    build_missing([name])
    if name in _failed:
        raise _failed[name]
    return paths(name, find_prefix())[1]


def build_missing(names, jobs: int | None = None, on_done=None) -> None:
    """Compile those of ``names`` that the cache does not hold, ``jobs`` at a time (default: all).

    A failure is recorded (:func:`built` raises it), not raised. ``on_done(name)`` is called as
    each compiled module is ready (or failed).
    """
    check_build_setting()
    prefix = find_prefix()
    problem = missing_toolchain(prefix)
    todo = []
    for name in dict.fromkeys(names):
        if name in _failed or (prefix is not None and os.path.isfile(paths(name, prefix)[1])):
            continue
        if problem is not None:
            _failed[name] = MissingToolchain(problem)
        else:
            todo.append(name)
    if not todo:
        return
    with ExitStack() as stack:
        locks = {name: stack.enter_context(open(paths(name, prefix)[2], "w")) for name in todo}
        mine = [n for n in todo if try_lock(locks[n])]
        _compile(mine, prefix, jobs, on_done)
        for name in todo:
            if name not in mine:  # another process compiles it: wait, then compile it if it did not
                with progress.task(f"{name}.cpp", "waiting for another process compiling"):
                    fcntl.flock(locks[name], fcntl.LOCK_EX)
                _compile([name], prefix, 1, on_done)


def _compile(names: list[str], prefix: str, jobs: int | None, on_done) -> None:
    """Compile the modules ``names`` (locked by this process) that are still missing, in parallel."""
    names = [n for n in names if not os.path.isfile(paths(n, prefix)[1])]
    if not names:
        return
    folder = os.path.dirname(paths(names[0], prefix)[1])
    estimate = max(BUILD_SECONDS.get(n, 90) for n in names)
    together = " at the same time" if len(names) > 1 and jobs != 1 else ""
    longest = "the longest " if len(names) > 1 else ""
    say(f"compiling {', '.join(f'{n}.cpp' for n in names)}{together}, once per Pinocchio version ({longest}about "
        f"{minutes(estimate)} on an idle core; cached in {folder}; Ctrl-C stops it)")

    def report(finished: children.Finished) -> None:
        name = finished.job.label.removesuffix(".cpp")
        if finished.ok:
            say(f"compiled {name}.cpp in {finished.seconds:.0f} s")
        else:
            log = "\n".join(finished.log.strip().splitlines()[-30:])
            _failed[name] = NativeBuildError(name, -1 if finished.returncode is None else finished.returncode, log)
        if on_done is not None:
            on_done(name)

    with tempfile.TemporaryDirectory(prefix="nvc_pin_sources_") as scratch:
        work = []
        for name in names:
            source, target, _ = paths(name, prefix)
            cmd = compile_command(name, source, target + ".tmp", prefix, scratch)
            work.append(children.Job(f"{name}.cpp", cmd, target, BUILD_SECONDS.get(name)))
        children.run(work, parallel=jobs or len(work), on_done=report)
