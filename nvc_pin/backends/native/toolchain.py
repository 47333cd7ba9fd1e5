"""The compiler and headers that build the native modules, and the compiler's command: :func:`compile_command`.

A module is compiled against the headers the ``pin`` wheel ships (its ``cmeel.prefix``, plus
``cmeel-eigen``) with ``$CXX`` (default ``g++``); :mod:`.children` runs the command.
``NVC_PIN_NATIVE_BUILD_FAIL=1`` replaces the source by one that does not compile (to check that a
failed build is reported).
"""

from __future__ import annotations

import glob
import os
import shutil
import sys
import sysconfig

#: the folder of the sources (``<name>.cpp``, shared ``*.hpp``)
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


def module_names() -> list[str]:
    """The modules of this folder (one ``<name>.cpp`` each), sorted."""
    return sorted(os.path.splitext(os.path.basename(p))[0] for p in glob.glob(os.path.join(HERE, "*.cpp")))


def compiler() -> str:
    """The C++ compiler that builds the modules (``$CXX``, default ``g++``)."""
    return os.environ.get("CXX", "g++")


def find_prefix() -> str | None:
    """The ``pin`` wheel's ``cmeel.prefix`` folder (its headers and libraries), or ``None``."""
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


def compile_command(name: str, source: str, output: str, prefix: str, scratch: str) -> list[str]:
    """The compiler's command that builds module ``name`` from ``source`` into ``output``.

    ``scratch`` is a folder that outlives the compiler, for the failing source of
    ``NVC_PIN_NATIVE_BUILD_FAIL=1``.
    """
    import numpy

    if os.environ.get("NVC_PIN_NATIVE_BUILD_FAIL") == "1":
        source = os.path.join(scratch, f"{name}.cpp")
        with open(source, "w", encoding="utf-8") as fh:
            fh.write("#error NVC_PIN_NATIVE_BUILD_FAIL=1 makes this build fail on purpose\n")
    inc = sysconfig.get_paths()["include"]
    return [
        compiler(), "-O2", "-std=c++17", "-fPIC", "-shared", "-w",
        *[f"-D{d}" for d in DEFINES], source,
        f"-I{HERE}", f"-I{prefix}/include", f"-I{prefix}/include/eigen3", f"-I{inc}", f"-I{numpy.get_include()}",
        f"-L{prefix}/lib", "-lpinocchio_default", f"-lboost_python{sys.version_info.major}{sys.version_info.minor}",
        "-leigenpy", *EXTRA_ARGS.get(name, []), f"-Wl,-rpath,{prefix}/lib", "-o", output,
    ]  # fmt: skip
