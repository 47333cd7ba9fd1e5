"""What the native modules are made of and how the build backend compiles them.

``setup.py`` (the package's build, run by ``pip install`` and ``python -m build``) loads this file
on its own, without importing nvc_pin, and compiles :data:`MODULES` against the headers of the
``pin`` wheel it builds with (its ``cmeel.prefix``, plus ``cmeel-eigen``) with ``$CXX`` (default
``g++``): every source once (:func:`object_command`), two at a time on two cores, then one link per
module (:func:`link_command`). The sources that instantiate Pinocchio's inline algorithms are
translation units of their own (``pin_calls.hpp`` says why), so that they compile in parallel and
only once. Only the standard library is imported here.
"""

from __future__ import annotations

import os
import shutil
import sys
import sysconfig

#: the folder of the sources (``*.cpp``, shared ``*.hpp``)
HERE = os.path.dirname(os.path.abspath(__file__))

#: each module's sources; a source listed under several modules is compiled once
MODULES = {
    "euler_sweeps": ["euler_sweeps.cpp", "pin_calls.cpp"],
    "ilqr_passes": ["ilqr_passes.cpp", "pin_calls.cpp"],
    "hybrid_sweeps": ["hybrid_sweeps.cpp", "pin_calls.cpp", "pin_contact.cpp", "impulse_derivatives.cpp"],
    "codegen": ["codegen.cpp", "codegen_tapes.cpp"],
    "legged_steps": ["legged_steps.cpp", "pin_calls.cpp", "pin_contact.cpp", "impulse_derivatives.cpp"],
}
#: Pinocchio's exported compile definitions (its CMake config): the joint variant needs them
DEFINES = [
    "BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30", "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12", "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "NDEBUG",
]
#: the optimisation per source (default -O2): the code generator runs once per model and the impulse
#: derivatives once per touchdown, so they are optimised less, to compile faster; the legged steps spend
#: their time in Pinocchio's library (-O1 measured as fast as -O2 on go1's trot horizon, 3 s less to compile)
OPTIMIZE = {"codegen.cpp": "-O1", "codegen_tapes.cpp": "-O1", "impulse_derivatives.cpp": "-O1",
            "legged_steps.cpp": "-O1"}
#: about how long each source takes to compile [s of one core of an idle AMD EPYC, g++ 12]: the longest
#: start first, so that two compilers finish together
SECONDS = {"impulse_derivatives.cpp": 57, "codegen_tapes.cpp": 57, "hybrid_sweeps.cpp": 41, "euler_sweeps.cpp": 38,
           "ilqr_passes.cpp": 25, "codegen.cpp": 23, "legged_steps.cpp": 20, "pin_calls.cpp": 12,
           "pin_contact.cpp": 7}
#: extra libraries per module: the code generator needs CppAD's (``cmeel-cppadcodegen``)
LIBRARIES = {"codegen": ["cppad_lib"]}


def module_names() -> list[str]:
    """The native modules, sorted."""
    return sorted(MODULES)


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


def object_command(source: str, output: str, prefix: str) -> list[str]:
    """The compiler's command that compiles ``source`` (a file name of :data:`HERE`) into the object ``output``."""
    import numpy

    return [
        compiler(), OPTIMIZE.get(source, "-O2"), "-std=c++17", "-fPIC", "-w", *[f"-D{d}" for d in DEFINES],
        f"-I{HERE}", f"-I{prefix}/include", f"-I{prefix}/include/eigen3", f"-I{sysconfig.get_paths()['include']}",
        f"-I{numpy.get_include()}", "-c", os.path.join(HERE, source), "-o", output,
    ]  # fmt: skip


def link_command(name: str, objects: list[str], output: str, prefix: str, rpaths: list[str]) -> list[str]:
    """The command that links module ``name`` from ``objects`` into ``output``: against the ``pin``
    wheel's libraries, found at run time through ``rpaths`` (and through the libraries that
    ``import pinocchio`` has loaded before the module, whatever the rpath)."""
    libs = ["pinocchio_default", f"boost_python{sys.version_info.major}{sys.version_info.minor}", "eigenpy",
            *LIBRARIES.get(name, [])]
    return [compiler(), "-shared", *objects, f"-L{prefix}/lib", *[f"-l{lib}" for lib in libs],
            *[f"-Wl,-rpath,{path}" for path in rpaths], "-o", output]
