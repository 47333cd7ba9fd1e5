"""The build of nvc_pin's compiled modules, run by ``pip install`` (editable too) and ``python -m build``.

The metadata is in ``pyproject.toml``; this file adds the C++ modules of
``nvc_pin/backends/native`` (their sources and commands: ``toolchain.py`` there), compiled against
the ``pin`` wheel of the build's environment, two compilers at a time. Each module is optional: a
machine without a C++ compiler, or a module that fails to compile, still installs, prints why, and
nvc_pin runs its pure-Python path there. What was built, and against which ``pin``, is written to
``_build_info.json`` beside the modules, which nvc_pin checks when it loads them.

Developers: after editing a ``.cpp`` or ``.hpp``, rebuild with ``pip install --no-build-isolation -e .``
(or ``python setup.py build_ext --inplace``).
"""

from __future__ import annotations

import glob
import importlib.util
import json
import os
import subprocess
import sys
import time

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

NATIVE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "nvc_pin", "backends", "native")
PACKAGE = "nvc_pin.backends.native"
BUILD_INFO = "_build_info.json"


def _native_package():
    """``nvc_pin/backends/native`` as a package of its own, loaded without importing nvc_pin (whose
    dependencies the build's environment does not have): its :mod:`toolchain` (the sources and
    commands) and :mod:`children` (the compilers as child processes, killed on Ctrl-C)."""
    spec = importlib.util.spec_from_file_location("_nvc_pin_native", os.path.join(NATIVE, "__init__.py"),
                                                  submodule_search_locations=[NATIVE])
    package = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = package
    spec.loader.exec_module(package)
    return importlib.import_module(f"{spec.name}.toolchain"), importlib.import_module(f"{spec.name}.children")


tools, children = _native_package()


def _say(message: str) -> None:
    print(f"nvc_pin build: {message}", file=sys.stderr, flush=True)


class BuildNative(build_ext):
    """Compiles every source of :data:`toolchain.MODULES` once, in parallel, then links each module.

    A module whose compile or link fails is left out (and said so); the install goes on.
    """

    def copy_extensions_to_source(self) -> None:
        """An editable install: the modules and the build's record go to the source tree."""
        super().copy_extensions_to_source()
        written = getattr(self, "build_info_path", None)
        if written and os.path.isfile(written):
            self.copy_file(written, os.path.join(NATIVE, BUILD_INFO))

    def _get_output_mapping(self):
        yield from super()._get_output_mapping()
        written = getattr(self, "build_info_path", None)
        if self.inplace and written:
            yield written, os.path.join(NATIVE, BUILD_INFO)

    def build_extensions(self) -> None:
        import pinocchio

        prefix = tools.find_prefix()
        info = {"pin": pinocchio.__version__, "python": sys.version, "built": [], "failed": {}, "reason": None}
        folder = os.path.dirname(self.get_ext_fullpath(self.extensions[0].name))
        os.makedirs(folder, exist_ok=True)
        problem = tools.missing_toolchain(prefix)
        if problem is not None:
            info["reason"] = problem
            _say(f"the compiled modules are not built ({problem}); nvc_pin installs and runs its pure-Python path")
        else:
            self._build_all(prefix, info)
        self.build_info_path = os.path.join(folder, BUILD_INFO)
        with open(self.build_info_path, "w", encoding="utf-8") as fh:
            json.dump(info, fh, indent=1)

    def _build_all(self, prefix: str, info: dict) -> None:
        os.makedirs(self.build_temp, exist_ok=True)
        sources = {src for ext in self.extensions for src in tools.MODULES[ext.name.rsplit("_nvc_", 1)[1]]}
        sources = sorted(sources, key=lambda src: -tools.SECONDS.get(src, 60))  # the longest first
        objects = {src: os.path.join(self.build_temp, src.replace(".cpp", ".o")) for src in sources}
        jobs = max(1, min(len(sources), os.cpu_count() or 1))
        newest_header = max(os.path.getmtime(p) for p in glob.glob(os.path.join(NATIVE, "*.hpp")))
        todo = [src for src in sources if not _up_to_date(objects[src], os.path.join(NATIVE, src), newest_header)]
        seconds = sum(tools.SECONDS.get(src, 60) for src in todo) / jobs
        _say(f"compiling {len(todo)} of the {len(sources)} sources of {len(self.extensions)} modules, {jobs} at a "
             f"time (about {seconds:.0f} s on an idle machine; a C++ compiler takes up to 3 GB; Ctrl-C stops them)")
        start = time.monotonic()
        failed_sources = {}

        def report(done) -> None:
            src = done.job.label
            _say(f"{src}: {'compiled' if done.ok else 'FAILED'} after {time.monotonic() - start:.0f} s")
            if not done.ok:
                lines = done.log.strip().splitlines() or ["the compiler was stopped"]
                failed_sources[src] = next((ln for ln in lines if "error" in ln), lines[-1])

        work = [children.Job(src, tools.object_command(src, objects[src] + ".tmp", prefix), objects[src],
                             tools.SECONDS.get(src)) for src in todo]
        children.run(work, parallel=jobs, on_done=report)
        # at run time the modules find pin's libraries through `import pinocchio` (loaded first) or this
        # rpath: nvc_pin/backends/native/ -> site-packages/cmeel.prefix/lib in an installed wheel
        rpaths = ["$ORIGIN/../../../cmeel.prefix/lib"]
        for ext in self.extensions:
            name = ext.name.rsplit("_nvc_", 1)[1]
            bad = [src for src in tools.MODULES[name] if src in failed_sources]
            if bad:
                info["failed"][name] = f"{bad[0]} did not compile: {failed_sources[bad[0]]}"
                _say(f"module {name} is left out: {info['failed'][name]}")
                continue
            target = self.get_ext_fullpath(ext.name)
            cmd = tools.link_command(name, [objects[s] for s in tools.MODULES[name]], target, prefix, rpaths)
            done = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if done.returncode != 0:
                info["failed"][name] = f"the link failed: {(done.stderr.strip().splitlines() or ['?'])[-1]}"
                _say(f"module {name} is left out: {info['failed'][name]}")
                continue
            info["built"].append(name)
        _say(f"built {', '.join(info['built']) or 'no module'} in {time.monotonic() - start:.0f} s")


def _up_to_date(target: str, source: str, newest_header: float) -> bool:
    """Whether the object ``target`` is newer than its source and every shared header (a rebuild after
    an edit compiles only what changed)."""
    return os.path.isfile(target) and os.path.getmtime(target) > max(os.path.getmtime(source), newest_header)


setup(
    ext_modules=[Extension(f"{PACKAGE}._nvc_{name}", sources=[], optional=True) for name in tools.module_names()],
    cmdclass={"build_ext": BuildNative},
)
