"""Why a compiled module is not there: the exceptions of the build, each with its data.

:func:`~nvc_pin.backends.native.load` catches them and records the reason in
:func:`~nvc_pin.backends.native.status`; the pure-Python path runs instead.
"""

from __future__ import annotations

from ...exceptions import NativeUnavailable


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

