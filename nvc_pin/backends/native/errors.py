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


class BuildingInBackground(NativeUnavailable):
    """An accelerator (:data:`~nvc_pin.backends.native.background.ACCELERATORS`) is not built yet;
    the background build compiles it.

    Attributes:
        name: the module; log: the background build's log file; fallback: what runs meanwhile.
    """

    def __init__(self, name: str, log: str, fallback: str = "the slower path runs"):
        self.name, self.log, self.fallback = name, log, fallback
        super().__init__(f"{name}.cpp is being compiled in the background (log: {log}); "
                         f"{fallback} until it is built")
