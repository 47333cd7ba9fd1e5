"""Optional compiled hot loops, built on first use.

Each ``<name>.cpp`` in this folder is one Boost.Python module ``_nvc_<name>``:
``euler_sweeps`` holds the semi-implicit Euler rollout and derivative sweep, which call
Pinocchio's C++ algorithms directly instead of one Python call per step (~10x faster on the
cart-pole); ``codegen`` writes C for one model's Euler step (:mod:`nvc_pin.backends.generated`, with
CppADCodeGen from ``cmeel-cppadcodegen``). A source is compiled once per Pinocchio version and
Python, against the headers the ``pin`` wheel ships (plus ``cmeel-eigen``), into ``$NVC_PIN_CACHE`` (default
``~/.cache/nvc_pin``). If anything is missing or the build fails, :func:`load` returns
``None`` and nvc_pin uses its pure-Python path, which computes the same numbers;
:func:`status` says which of the two happened (its ``kind``).

First use: a module that is not in the cache is compiled when a caller asks for it, with a
progress line on stderr every few seconds (each module takes one to three minutes of one core).
The first build also starts one background process (``python -m nvc_pin.backends.native --background``,
its log in ``$NVC_PIN_CACHE/build.log``) that compiles the other missing modules one after the
other in :data:`BUILD_ORDER` (the first beside the foreground build, the others at lower priority),
so that they are ready, or nearly, when they are needed. A module
of :data:`ACCELERATORS` (the code generator) only makes faster something that runs without it:
while it is not built, :func:`load` returns ``None`` at once (``kind`` :data:`BUILDING`), the
caller's fallback runs, and a later process finds it built.

Environment:

* ``NVC_PIN_NATIVE=0`` disables every module (the pure-Python path, on purpose).
* ``NVC_PIN_CACHE``: where the compiled modules are kept.
* ``NVC_PIN_BUILD=wait``: no background build; every module, the code generator too, is compiled
  in the foreground when first asked for (the tests set it, so that a test never runs a fallback
  because a build was still going on). Default ``background``.
* ``CXX``: the C++ compiler (default ``g++``).
* ``NVC_PIN_NATIVE_BUILD_FAIL=1`` makes every build fail in the compiler, as a broken source
  would (to check that a failed build is reported: ``python -m nvc_pin.backends.native --require``
  then exits 1). Modules already in the cache still load.
"""

from __future__ import annotations

import fcntl
import glob
import hashlib
import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import sysconfig
import tempfile
import threading
import time
from contextlib import contextmanager
from functools import cache

from ...exceptions import NativeUnavailable

HERE = os.path.dirname(os.path.abspath(__file__))
#: Pinocchio's exported compile definitions (its CMake config): the joint variant needs them
DEFINES = [
    "BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30", "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12", "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "NDEBUG",
]

#: extra compiler arguments per module: the code generator needs CppAD's library
#: (``cmeel-cppadcodegen``, which brings ``cmeel-cppad``) and is optimized less, to build faster
#: (its speed matters only when a model's code is generated, once per model)
EXTRA_ARGS = {"codegen": ["-O1", "-lcppad_lib"]}

#: :func:`status` ``kind`` values
OK = "ok"  # loaded: the compiled path runs
DISABLED = "disabled"  # NVC_PIN_NATIVE=0: the pure-Python path, on purpose
NO_TOOLCHAIN = "no toolchain"  # no compiler or headers on this machine: the pure-Python path
FAILED = "failed"  # compiler and headers are there, yet the build or the import failed: a bug
BUILDING = "building"  # an accelerator being compiled in the background: the fallback runs meanwhile
NOT_LOADED = "not loaded"  # not asked for yet

#: the order in which the background build compiles the missing modules (the cart-pole's first)
BUILD_ORDER = ("euler_sweeps", "ilqr_passes", "codegen", "hybrid_sweeps")
#: modules that only make faster something that runs without them, and what runs instead: while
#: one is not built, its first use returns ``None`` at once and leaves it to the background build
ACCELERATORS = {"codegen": "Pinocchio's algorithms run instead of the generated step"}
#: about how long one build takes on one core of a 2-core machine [s], for the progress lines
BUILD_SECONDS = {"euler_sweeps": 80, "ilqr_passes": 70, "hybrid_sweeps": 90, "codegen": 130}
#: seconds between two progress lines when stderr is not a terminal (a terminal's line is redrawn every second)
PROGRESS_EVERY = 8.0

_status: dict[str, dict] = {}


class NativeBuildError(NativeUnavailable):
    """The compiler ran and failed on ``<name>.cpp``.

    Attributes:
        name: the module; returncode: the compiler's exit status; stderr: its last lines.
    """

    def __init__(self, name: str, returncode: int, stderr: str):
        self.name = name
        self.returncode = returncode
        self.stderr = stderr
        lines = stderr.strip().splitlines()
        first_error = next((ln for ln in lines if "error" in ln), lines[-1] if lines else None)
        super().__init__(f"{name}.cpp did not compile: {first_error or f'the compiler exited with {returncode}'}")


class MissingToolchain(NativeUnavailable):
    """No compiler or no headers on this machine: nothing can be compiled (the pure-Python path runs).

    Attributes:
        reason: what is missing and how to install it.
    """

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(reason)


class BuildingInBackground(NativeUnavailable):
    """An accelerator (:data:`ACCELERATORS`) is not built yet; the background build compiles it.

    Attributes:
        name: the module; log: the background build's log file.
    """

    def __init__(self, name: str, log: str):
        self.name, self.log = name, log
        super().__init__(f"{name}.cpp is being compiled in the background (log: {log}); "
                         f"{ACCELERATORS.get(name, 'the slower path runs')} until it is built")


def status(name: str = "euler_sweeps") -> dict:
    """Whether the native module ``name`` is in use, and why not.

    Returns:
        ``{"available": bool, "kind": OK | DISABLED | NO_TOOLCHAIN | FAILED | BUILDING | NOT_LOADED,
        "reason": str, "path": str | None, "log": str}`` (``log``: the compiler's last lines
        after a failed build, else empty).
    """
    default = {"available": False, "kind": NOT_LOADED, "reason": "not loaded yet", "path": None, "log": ""}
    return dict(_status.get(name, default))


def enabled() -> bool:
    """``False`` when ``NVC_PIN_NATIVE=0`` turns every compiled module off."""
    return os.environ.get("NVC_PIN_NATIVE", "1") != "0"


def background_builds() -> bool:
    """``False`` when ``NVC_PIN_BUILD=wait``: every module is then compiled in the foreground."""
    return os.environ.get("NVC_PIN_BUILD", "background") != "wait"


def module_names() -> list[str]:
    """The modules of this folder (one ``<name>.cpp`` each), sorted."""
    return sorted(os.path.splitext(os.path.basename(p))[0] for p in glob.glob(os.path.join(HERE, "*.cpp")))


def compiler() -> str:
    """The C++ compiler that builds the modules (``$CXX``, default ``g++``)."""
    return os.environ.get("CXX", "g++")


def _prefix() -> str | None:
    import pinocchio

    path = os.path.abspath(pinocchio.__file__)
    while path != os.path.dirname(path):
        path = os.path.dirname(path)
        cand = os.path.join(path, "cmeel.prefix")
        if os.path.isdir(os.path.join(cand, "include", "pinocchio")):
            return cand
    return None


def missing_toolchain(prefix: str | None) -> str | None:
    """Why nothing can be compiled here (no headers, no compiler), or ``None``."""
    if prefix is None:
        return "the pin wheel's headers (cmeel.prefix/include) were not found"
    if not os.path.isdir(os.path.join(prefix, "include", "eigen3")):
        return "Eigen headers missing: pip install cmeel-eigen"
    if shutil.which(compiler()) is None:
        return f"no C++ compiler {compiler()!r} on the PATH (install g++ or set CXX)"
    return None


# ------------------------------------------------------------------ progress
class _Progress:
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
            about = f" (about {_minutes(estimate)} on an idle core)" if estimate and doing == "compiling" else ""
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


_progress = _Progress()


def _minutes(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min"


def _say(message: str) -> None:
    if not _Progress.quiet:
        print(f"nvc_pin: {message}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------ building
def _build(name: str, source: str, target: str, prefix: str, extra: list[str] | None = None) -> None:
    """Compile ``source`` into ``target``; :class:`NativeBuildError` when the compiler fails."""
    import numpy

    with tempfile.TemporaryDirectory(prefix="nvc_pin_build_") as tmp:
        if os.environ.get("NVC_PIN_NATIVE_BUILD_FAIL") == "1":
            source = os.path.join(tmp, f"{name}.cpp")
            with open(source, "w", encoding="utf-8") as fh:
                fh.write("#error NVC_PIN_NATIVE_BUILD_FAIL=1 makes this build fail on purpose\n")
        inc = sysconfig.get_paths()["include"]
        cmd = [
            compiler(), "-O2", "-std=c++17", "-fPIC", "-shared", "-w",
            *[f"-D{d}" for d in DEFINES], source,
            f"-I{HERE}", f"-I{prefix}/include", f"-I{prefix}/include/eigen3", f"-I{inc}", f"-I{numpy.get_include()}",
            f"-L{prefix}/lib", "-lpinocchio_default", f"-lboost_python{sys.version_info.major}{sys.version_info.minor}",
            "-leigenpy", *(extra or []), f"-Wl,-rpath,{prefix}/lib", "-o", target + ".tmp",
        ]  # fmt: skip
        with _progress.task(name, "compiling"):
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1200)
    if proc.returncode != 0:
        raise NativeBuildError(name, proc.returncode, "\n".join(proc.stderr.strip().splitlines()[-30:]))
    os.replace(target + ".tmp", target)


def load_together(names) -> list:
    """:func:`load` of each name, the missing ones compiled at the same time (one compiler
    process each: threads suffice); the first use of the generated step needs two modules.

    With background builds (the default), the accelerators among ``names`` are asked for after
    the others: a missing one is then left to the background build that the others started.
    """
    from concurrent.futures import ThreadPoolExecutor

    names = list(names)
    now = [n for n in names if not (background_builds() and n in ACCELERATORS)]
    with ThreadPoolExecutor(max_workers=max(1, len(now))) as pool:
        loaded = dict(zip(now, pool.map(load, now)))
    return [loaded[n] if n in loaded else load(n) for n in names]


def _cache_dir() -> str:
    """``$NVC_PIN_CACHE``, default ``~/.cache/nvc_pin`` (created)."""
    path = os.environ.get("NVC_PIN_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "nvc_pin"))
    os.makedirs(path, exist_ok=True)
    return path


def _cache_key(source: str, prefix: str) -> str:
    """The build's key: the source, the shared headers, Pinocchio's version and prefix, Python."""
    import pinocchio

    digest = hashlib.sha256()
    for path in [source, *sorted(glob.glob(os.path.join(HERE, "*.hpp")))]:
        with open(path, "rb") as fh:
            digest.update(fh.read())
    digest.update(pinocchio.__version__.encode() + prefix.encode() + sys.version.encode())
    return digest.hexdigest()[:16]


def _paths(name: str, prefix: str) -> tuple[str, str, str]:
    """``(source, target, lock)`` of module ``name``."""
    source = os.path.join(HERE, f"{name}.cpp")
    key, cache_dir = _cache_key(source, prefix), _cache_dir()
    target = os.path.join(cache_dir, f"_nvc_{name}_{key}{sysconfig.get_config_var('EXT_SUFFIX') or '.so'}")
    return source, target, os.path.join(cache_dir, f"build_{name}_{key}.lock")


def _failure_note(target: str) -> str:
    """Where the background build leaves the compiler's output of a failed build of ``target``."""
    return os.path.splitext(target)[0] + ".failed"


def _try_lock(fh) -> bool:
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


def _compile_once(name: str, source: str, target: str, lock_path: str, prefix: str) -> None:
    """Build ``target`` unless it is there; one build at a time across processes (a build that
    another process has started is waited for)."""
    with open(lock_path, "w") as lock:
        if not _try_lock(lock):
            with _progress.task(name, "waiting for another process compiling"):
                fcntl.flock(lock, fcntl.LOCK_EX)
        if os.path.isfile(target):
            return
        if background_builds():
            _start_background(exclude=name)
        _say(f"compiling {name}.cpp, once per Pinocchio version (about {_minutes(BUILD_SECONDS.get(name, 90))} "
             f"on one core; cached in {os.path.dirname(target)})")
        start = time.monotonic()
        _build(name, source, target, prefix, EXTRA_ARGS.get(name))
        _say(f"compiled {name}.cpp in {time.monotonic() - start:.0f} s")
        if os.path.isfile(_failure_note(target)):
            os.remove(_failure_note(target))


def _background_log() -> str:
    return os.path.join(_cache_dir(), "build.log")


def _background_running(cache_dir: str) -> bool:
    with open(os.path.join(cache_dir, "background_build.lock"), "w") as fh:
        if _try_lock(fh):
            fcntl.flock(fh, fcntl.LOCK_UN)
            return False
    return True


def _missing(prefix: str) -> list[str]:
    """The modules of :data:`BUILD_ORDER` (then the others) that are not in the cache and whose
    background build has not failed (a foreground build retries those)."""
    names = [n for n in BUILD_ORDER if n in module_names()] + [n for n in module_names() if n not in BUILD_ORDER]
    targets = {n: _paths(n, prefix)[1] for n in names}
    return [n for n in names if not os.path.isfile(targets[n]) and not os.path.isfile(_failure_note(targets[n]))]


def _start_background(exclude: str | None = None) -> None:
    """Start the background build (``python -m nvc_pin.backends.native --background``) unless one runs
    or nothing but ``exclude`` (compiled in the foreground) is missing; say so once per process."""
    prefix = _prefix()
    cache_dir = _cache_dir()
    if prefix is None or _background_running(cache_dir):
        return
    missing = [n for n in _missing(prefix) if n != exclude]
    if not missing:
        return
    env = dict(os.environ, NVC_PIN_BUILD="wait")
    with open(_background_log(), "a", encoding="utf-8") as log:
        # same session (so that its lower priority counts against this one's compiler where the kernel
        # groups CPU time by session), own process group (Ctrl-C on the caller does not stop it)
        subprocess.Popen([sys.executable, "-m", "nvc_pin.backends.native", "--background"], stdin=subprocess.DEVNULL,
                         stdout=log, stderr=subprocess.STDOUT, env=env, close_fds=True)
    if not _said_background:
        _said_background.append(True)
        total = sum(BUILD_SECONDS.get(n, 90) for n in missing)
        _say(f"the native modules not yet built ({', '.join(missing)}) are compiled in the background, one "
             f"after the other (about {_minutes(total)} in all; log: {_background_log()})")


_said_background: list[bool] = []


def background_build() -> int:
    """The background build's body (``python -m nvc_pin.backends.native --background``): compile every
    missing module in :data:`BUILD_ORDER`, one at a time, skipping those that another process is
    compiling; exit at once if another background build runs. Returns the number of failures."""
    cache_dir = _cache_dir()
    with open(os.path.join(cache_dir, "background_build.lock"), "w") as running:
        if not _try_lock(running):
            return 0
        _Progress.quiet = True  # one line per module in the log instead
        try:
            os.setpgid(0, 0)  # out of the caller's process group: its Ctrl-C is not for this build
            signal.signal(signal.SIGHUP, signal.SIG_IGN)  # nor is the closing of its terminal
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        except OSError:
            pass
        prefix = _prefix()
        if prefix is None or missing_toolchain(prefix) is not None:
            print(f"{time.strftime('%Y-%m-%d %H:%M:%S')} nothing built: {missing_toolchain(prefix)}", flush=True)
            return 0
        tried: set[str] = set()
        failures = built = 0
        while todo := [n for n in _missing(prefix) if n not in tried]:
            if built == 1:  # the first one compiled is the one a run most likely waits for; the rest can wait
                try:
                    os.nice(10)
                except OSError:
                    pass
            name = todo[0]
            tried.add(name)
            source, target, lock_path = _paths(name, prefix)
            with open(lock_path, "w") as lock:
                if not _try_lock(lock):
                    continue  # another process compiles it in the foreground
                if os.path.isfile(target):
                    continue
                start = time.monotonic()
                stamp = time.strftime("%Y-%m-%d %H:%M:%S")
                built += 1
                try:
                    _build(name, source, target, prefix, EXTRA_ARGS.get(name))
                except Exception as exc:  # report, go on with the next module
                    failures += 1
                    log = getattr(exc, "stderr", "")
                    print(f"{stamp} {name}: failed: {exc}\n{log}", flush=True)
                    with open(_failure_note(target), "w", encoding="utf-8") as fh:
                        fh.write(f"{exc}\n{log}")
                    continue
                print(f"{stamp} {name}: compiled in {time.monotonic() - start:.0f} s", flush=True)
        return failures


def _built(name: str, source: str) -> str:
    """The path of the compiled ``name``, compiled now when the cache does not hold it.

    Raises:
        MissingToolchain: it is not cached and cannot be compiled here.
        BuildingInBackground: an accelerator that is not built yet (background builds on).
        NativeBuildError: the compiler failed.
    """
    prefix = _prefix()
    problem = missing_toolchain(prefix)
    if prefix is None:
        raise MissingToolchain(problem)
    source, target, lock_path = _paths(name, prefix)
    if not os.path.isfile(target):
        if problem is not None:
            raise MissingToolchain(problem)
        if background_builds() and name in ACCELERATORS:
            note = _failure_note(target)
            if os.path.isfile(note):  # the background build failed: say so (a foreground build retries)
                with open(note, encoding="utf-8") as fh:
                    first, _, log = fh.read().partition("\n")
                raise NativeBuildError(name, 1, log or first)
            _start_background()
            raise BuildingInBackground(name, _background_log())
        _compile_once(name, source, target, lock_path, prefix)
    return target


@cache
def load(name: str = "euler_sweeps"):
    """The compiled module ``_nvc_<name>`` from ``<name>.cpp``, or ``None`` (see
    :func:`status` for the reason)."""
    st = _status.setdefault(name, status(name))
    if not enabled():
        st.update(kind=DISABLED, reason="disabled by NVC_PIN_NATIVE=0")
        return None
    source = os.path.join(HERE, f"{name}.cpp")
    if not os.path.isfile(source):
        st.update(kind=FAILED, reason=f"no source {name}.cpp in {HERE}")
        return None
    try:
        target = _built(name, source)
        spec = importlib.util.spec_from_file_location(f"_nvc_{name}", target)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except MissingToolchain as exc:
        st.update(kind=NO_TOOLCHAIN, reason=exc.reason)
        return None
    except BuildingInBackground as exc:
        st.update(kind=BUILDING, reason=str(exc))
        _say(str(exc))
        return None
    except NativeBuildError as exc:
        st.update(kind=FAILED, reason=str(exc), log=exc.stderr)
        return None
    except Exception as exc:  # any other failure (an import error, a timeout): keep the pure-Python path
        st.update(kind=FAILED, reason=f"{type(exc).__name__}: {exc}")
        return None
    st.update(available=True, kind=OK, reason="ok", path=target)
    return module
