"""The background build: the missing native modules compiled one after the other by another process.

The first foreground build of a process starts ``python -m nvc_pin.backends.native --background``
(:func:`start_background`, its log in ``$NVC_PIN_CACHE/build.log``), which compiles every other
missing module in :data:`BUILD_ORDER` (:func:`background_build`), the first beside the foreground
build, the others at lower priority, so that they are ready, or nearly, when they are needed.
``NVC_PIN_BUILD=wait`` turns it off (:func:`background_builds`).
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import time

from .cache_paths import cache_dir, failure_note, paths, try_lock
from .progress import BUILD_SECONDS, Progress, minutes, say
from .toolchain import EXTRA_ARGS, compile_module, find_prefix, missing_toolchain, module_names

#: the order in which the background build compiles the missing modules (the cart-pole's first)
BUILD_ORDER = ("euler_sweeps", "ilqr_passes", "codegen", "hybrid_sweeps")
#: modules that only make faster something that runs without them, and what runs instead: while
#: one is not built, its first use returns ``None`` at once and leaves it to the background build
ACCELERATORS = {"codegen": "Pinocchio's algorithms run instead of the generated step"}


def background_builds() -> bool:
    """``False`` when ``NVC_PIN_BUILD=wait``: every module is then compiled in the foreground."""
    return os.environ.get("NVC_PIN_BUILD", "background") != "wait"


def background_log() -> str:
    """The background build's log file, ``$NVC_PIN_CACHE/build.log``."""
    return os.path.join(cache_dir(), "build.log")


def background_running(folder: str) -> bool:
    """Whether a background build holds its lock in the cache ``folder``."""
    with open(os.path.join(folder, "background_build.lock"), "w") as fh:
        if try_lock(fh):
            fcntl.flock(fh, fcntl.LOCK_UN)
            return False
    return True


def missing_modules(prefix: str) -> list[str]:
    """The modules of :data:`BUILD_ORDER` (then the others) that are not in the cache and whose
    background build has not failed (a foreground build retries those)."""
    names = [n for n in BUILD_ORDER if n in module_names()] + [n for n in module_names() if n not in BUILD_ORDER]
    targets = {n: paths(n, prefix)[1] for n in names}
    return [n for n in names if not os.path.isfile(targets[n]) and not os.path.isfile(failure_note(targets[n]))]


def start_background(exclude: str | None = None) -> None:
    """Start the background build (``python -m nvc_pin.backends.native --background``) unless one runs
    or nothing but ``exclude`` (compiled in the foreground) is missing; say so once per process."""
    prefix = find_prefix()
    folder = cache_dir()
    if prefix is None or background_running(folder):
        return
    missing = [n for n in missing_modules(prefix) if n != exclude]
    if not missing:
        return
    env = dict(os.environ, NVC_PIN_BUILD="wait")
    with open(background_log(), "a", encoding="utf-8") as log:
        # same session (so that its lower priority counts against this one's compiler where the kernel
        # groups CPU time by session), own process group (Ctrl-C on the caller does not stop it)
        subprocess.Popen([sys.executable, "-m", "nvc_pin.backends.native", "--background"], stdin=subprocess.DEVNULL,
                         stdout=log, stderr=subprocess.STDOUT, env=env, close_fds=True)
    if not _said_background:
        _said_background.append(True)
        total = sum(BUILD_SECONDS.get(n, 90) for n in missing)
        say(f"the native modules not yet built ({', '.join(missing)}) are compiled in the background, one "
             f"after the other (about {minutes(total)} in all; log: {background_log()})")


_said_background: list[bool] = []


def background_build() -> int:
    """The background build's body (``python -m nvc_pin.backends.native --background``): compile every
    missing module in :data:`BUILD_ORDER`, one at a time, skipping those that another process is
    compiling; exit at once if another background build runs. Returns the number of failures."""
    folder = cache_dir()
    with open(os.path.join(folder, "background_build.lock"), "w") as running:
        if not try_lock(running):
            return 0
        Progress.quiet = True  # one line per module in the log instead
        try:
            os.setpgid(0, 0)  # out of the caller's process group: its Ctrl-C is not for this build
            signal.signal(signal.SIGHUP, signal.SIG_IGN)  # nor is the closing of its terminal
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        except OSError:
            pass
        prefix = find_prefix()
        if prefix is None or missing_toolchain(prefix) is not None:
            print(f"{time.strftime('%Y-%m-%d %H:%M:%S')} nothing built: {missing_toolchain(prefix)}", flush=True)
            return 0
        tried: set[str] = set()
        failures = built = 0
        while todo := [n for n in missing_modules(prefix) if n not in tried]:
            if built == 1:  # the first one compiled is the one a run most likely waits for; the rest can wait
                try:
                    os.nice(10)
                except OSError:
                    pass
            name = todo[0]
            tried.add(name)
            source, target, lock_path = paths(name, prefix)
            with open(lock_path, "w") as lock:
                if not try_lock(lock):
                    continue  # another process compiles it in the foreground
                if os.path.isfile(target):
                    continue
                start = time.monotonic()
                stamp = time.strftime("%Y-%m-%d %H:%M:%S")
                built += 1
                try:
                    compile_module(name, source, target, prefix, EXTRA_ARGS.get(name))
                except Exception as exc:  # report, go on with the next module
                    failures += 1
                    log = getattr(exc, "stderr", "")
                    print(f"{stamp} {name}: failed: {exc}\n{log}", flush=True)
                    with open(failure_note(target), "w", encoding="utf-8") as fh:
                        fh.write(f"{exc}\n{log}")
                    continue
                print(f"{stamp} {name}: compiled in {time.monotonic() - start:.0f} s", flush=True)
        return failures
