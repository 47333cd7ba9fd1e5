"""A module's compiled file, compiled now when the cache does not hold it: :func:`built`.

One build of a module at a time across processes (a lock file beside the target); a build that
another process has started is waited for. The first foreground build starts the background build
of the other missing modules (:mod:`.background`); an accelerator that is not built yet is left
to it (:class:`~.errors.BuildingInBackground`).
"""

from __future__ import annotations

import fcntl
import os
import time

from .background import ACCELERATORS, background_builds, background_log, start_background
from .cache_paths import failure_note, paths, try_lock
from .errors import BuildingInBackground, MissingToolchain, NativeBuildError
from .progress import BUILD_SECONDS, minutes, progress, say
from .toolchain import EXTRA_ARGS, compile_module, find_prefix, missing_toolchain


def compile_once(name: str, source: str, target: str, lock_path: str, prefix: str) -> None:
    """Build ``target`` unless it is there; one build at a time across processes (a build that
    another process has started is waited for)."""
    with open(lock_path, "w") as lock:
        if not try_lock(lock):
            with progress.task(name, "waiting for another process compiling"):
                fcntl.flock(lock, fcntl.LOCK_EX)
        if os.path.isfile(target):
            return
        if background_builds():
            start_background(exclude=name)
        say(f"compiling {name}.cpp, once per Pinocchio version (about {minutes(BUILD_SECONDS.get(name, 90))} "
             f"on one core; cached in {os.path.dirname(target)})")
        start = time.monotonic()
        compile_module(name, source, target, prefix, EXTRA_ARGS.get(name))
        say(f"compiled {name}.cpp in {time.monotonic() - start:.0f} s")
        if os.path.isfile(failure_note(target)):
            os.remove(failure_note(target))


def built(name: str) -> str:
    """The path of the compiled ``name``, compiled now when the cache does not hold it.

    Raises:
        MissingToolchain: it is not cached and cannot be compiled here.
        BuildingInBackground: an accelerator that is not built yet (background builds on).
        NativeBuildError: the compiler failed.
    """
    prefix = find_prefix()
    problem = missing_toolchain(prefix)
    if prefix is None:
        raise MissingToolchain(problem)
    source, target, lock_path = paths(name, prefix)
    if not os.path.isfile(target):
        if problem is not None:
            raise MissingToolchain(problem)
        if background_builds() and name in ACCELERATORS:
            note = failure_note(target)
            if os.path.isfile(note):  # the background build failed: say so (a foreground build retries)
                with open(note, encoding="utf-8") as fh:
                    first, _, log = fh.read().partition("\n")
                raise NativeBuildError(name, 1, log or first)
            start_background()
            raise BuildingInBackground(name, background_log(), ACCELERATORS.get(name, "the slower path runs"))
        compile_once(name, source, target, lock_path, prefix)
    return target
