"""Generated C code of one robot's semi-implicit Euler step, compiled once per model.

Pinocchio's C++ algorithms visit the kinematic tree joint by joint through a variant, which
costs more than the arithmetic on a small robot (the cart-pole's ABA derivatives take about
2 us for two joints). :func:`generated_step` instead records ``aba``, ``integrate`` and
``difference`` of the model on a CppAD tape (``nvc_pin/backends/native/codegen.cpp``, CppADCodeGen),
writes three straight-line C functions and compiles them with the system C compiler:

* ``step``: ``(q, v, tau, dt) -> (q', v')``, the step of :class:`~nvc_pin.dynamics.discretization.SemiImplicitEuler`;
* ``vjp``: ``lam -> (F_x^T lam, F_tau^T lam)``, one reverse sweep: all the costate recursion
  of eq. (6) needs, without forming ``F_x`` (the paper's point: two vector ODEs);
* ``jac``: ``F_x`` and ``F_tau`` on the tangent spaces, what a Riccati pass (iLQR) needs.

The library lands in ``$NVC_PIN_CACHE`` (as :mod:`nvc_pin.backends.native`), keyed by the model's
serialization and the generator's build. It is compiled in the foreground when first needed (about
a second for the cart-pole), the C compiler a child of this process
(:mod:`nvc_pin.backends.native.children`: the progress line while it runs; on Ctrl-C or SIGTERM it
is killed and its output deleted). The values equal Pinocchio's to rounding (tested:
the step, the Jacobians and the vector-Jacobian product against ``pin.aba``,
``pin.computeABADerivatives`` and central finite differences on the manifold).

The code holds the model's parameters as constants: a model changed in place after its step was
generated needs a new discretization (its serialization, hence its key, changes with it).

Models: those on a flat manifold (vector spaces and SO(2), ``Robot.is_flat``) with
``nv <= MAX_NV``; other models keep Pinocchio's compiled sweeps. A step that cannot be
generated or compiled leaves ``None`` and a reason in :func:`status`.
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import os
import re
import sys

import pinocchio as pin

from . import native
from .native import children
from .native.cache_paths import cache_dir

#: largest model generated: the Jacobian's code grows as nv^3 and compiles slowly beyond
MAX_NV = 12
#: a generated Jacobian above this size of C is not compiled: it would run slower than
#: Pinocchio's analytic derivatives and take about a minute to compile (ur5, 714 KB: a sweep of
#: 30.1 against 7.8 us per step, 53 s to compile; the biped, 66 KB: 2.8 against 6.5 us, 1.1 s;
#: ``python benchmarks/bench_generated.py``)
JAC_MAX_BYTES = 200_000

_status: dict[str, str] = {}
_loaded: dict[str, GeneratedStep] = {}


class GeneratedStep:
    """The compiled functions of one model (addresses for :mod:`nvc_pin.backends.native`'s loops).

    Attributes:
        step, vjp: addresses of ``void f(const double* x, double* y)`` (module docstring).
        jac: address of the Jacobian, compiled on first access (its code is several times
            the size of the others, and NVC's update never needs it).
        nq, nv: the model's dimensions; path: the library of ``step`` and ``vjp``.
    """

    def __init__(self, generator, model: pin.Model, key: str):
        self._generator, self._model, self._key = generator, model, key
        self.nq, self.nv = model.nq, model.nv
        self.path = _compiled(generator, model, key, "step")
        self._lib = ctypes.CDLL(self.path)
        self.step = _address(self._lib, "nvc_step")
        self.vjp = _address(self._lib, "nvc_vjp")
        self._jac: int | None = None
        self._jac_lib = None
        #: why there is no generated Jacobian (``None``: there is one, or it was not asked for yet)
        self.jacobian_note: str | None = None

    @property
    def jac(self) -> int | None:
        """The Jacobian's address, or ``None`` when its C exceeds :data:`JAC_MAX_BYTES` (then
        Pinocchio's analytic derivatives are faster: sweeps use them at the generated states)."""
        if self._jac is None and self.jacobian_note is None:
            path = _compiled(self._generator, self._model, self._key, "jac", JAC_MAX_BYTES)
            if path is None:
                self.jacobian_note = f"its generated C exceeds {JAC_MAX_BYTES} bytes: Pinocchio's derivatives"
            else:
                self._jac_lib = ctypes.CDLL(path)
                self._jac = _address(self._jac_lib, "nvc_jac")
        return self._jac


def _address(lib: ctypes.CDLL, name: str) -> int:
    return ctypes.cast(getattr(lib, name), ctypes.c_void_p).value


def status(model: pin.Model | None = None) -> str:
    """Why the last :func:`generated_step` call (for ``model``, or any) returned what it did."""
    if model is None:
        return _status.get("last", "not requested yet")
    return _status.get(_key_of(model), "not requested yet")


def _key_of(model: pin.Model) -> str:
    digest = hashlib.sha256(model.saveToString().encode())
    digest.update(str(native.status("codegen").get("path")).encode())
    return digest.hexdigest()[:20]


def eligible(model: pin.Model, flat: bool) -> str | None:
    """``None`` when the step of ``model`` can be generated, else the reason."""
    if not flat:
        return "the model is not on a flat manifold (a free flyer, spherical or planar joint)"
    if model.nv > MAX_NV:
        return f"nv = {model.nv} > MAX_NV = {MAX_NV}"
    return None


def generated_step(model: pin.Model, flat: bool) -> GeneratedStep | None:
    """The compiled step of ``model`` (generated and compiled on first use), or ``None``."""
    reason = eligible(model, flat)
    if reason is not None:
        _status["last"] = reason
        return None
    generator = native.load("codegen")
    if generator is None:
        _status["last"] = "the code generator did not build: " + native.status("codegen")["reason"]
        return None
    key = _key_of(model)
    if key in _loaded:
        _status["last"] = "ok"
        return _loaded[key]
    try:
        out = GeneratedStep(generator, model, key)
    except Exception as exc:  # keep Pinocchio's sweeps
        _status[key] = _status["last"] = f"{type(exc).__name__}: {exc}"
        return None
    _loaded[key] = out
    _status[key] = _status["last"] = "ok"
    return out


def _check_temporaries(text: str) -> None:
    """Each generated function declares its temporaries ``v`` large enough (a guard against a
    CppADCodeGen version that counts them differently)."""
    for body in text.split("\nvoid ")[1:]:
        declared = re.search(r"double v\[(\d+)\]", body)
        used = [int(i) for i in re.findall(r"\bv\[(\d+)\]", body.replace(declared.group(0), "", 1))] if declared else []
        if declared is None or (used and max(used) >= int(declared.group(1))):
            raise RuntimeError(f"generated function {body.split('(')[0]!r}: temporaries out of range")


def _compiled(generator, model: pin.Model, key: str, part: str, max_bytes: int | None = None) -> str | None:
    """The shared library of ``part`` (``"step"`` or ``"jac"``) of the model, generated and
    compiled on first use; ``None`` when the source exceeds ``max_bytes`` (remembered).

    The C compiler runs in the foreground, a child of this process (:mod:`nvc_pin.backends.native.children`:
    the progress line while it runs; killed, and its output deleted, on Ctrl-C or SIGTERM).
    """
    cache = cache_dir()
    target = os.path.join(cache, f"{part}_{key}.so")
    too_large = target[:-3] + ".too-large"
    if os.path.isfile(target):
        return target
    if os.path.isfile(too_large):
        return None
    with open(os.path.join(cache, f"{part}_{key}.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one build per model across processes (an flock: none is left stale)
        if os.path.isfile(target):
            return target
        source = os.path.join(cache, f"{part}_{key}.c")
        text = generator.generate(model, part)
        if max_bytes is not None and len(text) > max_bytes:
            with open(too_large, "w") as fh:
                fh.write(f"{len(text)} bytes\n")
            return None
        _check_temporaries(text)
        with open(source, "w") as fh:
            fh.write(text)
        cmd = [os.environ.get("CC", "cc"), "-O1", "-fPIC", "-shared", source, "-lm", "-o", target + ".tmp"]
        label = f"the generated {part} of a model (nq={model.nq}, nv={model.nv}, {os.path.basename(source)})"
        (done,) = children.run([children.Job(label, cmd, target)])
        if not done.ok:
            lines = done.log.strip().splitlines()
            raise RuntimeError(lines[-1] if lines else "the C compiler failed")
        print(f"nvc_pin: compiled {label} in {done.seconds:.1f} s", file=sys.stderr)
    return target
