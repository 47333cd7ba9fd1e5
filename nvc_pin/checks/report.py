"""The checker's result: one :class:`DerivativeRow` per quantity, gathered in a :class:`DerivativeReport`.

Each row is the worst entry of a quantity over every random state it was checked at: the entry
whose ``|analytic - central difference| / tolerance`` is largest (:mod:`.fd` for the tolerance).
Its error and tolerance are reported relative to the largest entry of that quantity's
central-difference Jacobian at that state (``max_ij |D_ij|``), so ``1e-9`` means "a billionth of
the quantity's own size", whatever its units.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

import numpy as np

from .fd import SAFETY, CentralDifference
from .names import entry


@dataclass(frozen=True)
class DerivativeRow:
    """The check of one quantity (e.g. ``"euler F_x (compiled)"``).

    Attributes:
        quantity: what was checked, and on which path.
        where: the worst entry, named (``"F_x[v:hinge, q:slider] at state 2"``).
        error: ``|A_ij - D_ij|`` there, relative to the quantity's largest entry (see the module).
        tolerance: ``tol_ij`` there, on the same scale.
        ratio: ``error / tolerance`` (> 1: the check fails; ``inf`` for a non-finite entry).
        largest_error: the largest relative error over every entry and state (it may sit at an
            entry whose tolerance is larger).
        states: how many random states (or trajectories) were checked.
    """

    quantity: str
    where: str
    error: float
    tolerance: float
    ratio: float
    largest_error: float
    states: int

    @property
    def passed(self) -> bool:
        """Whether every entry is within its tolerance."""
        return bool(self.ratio <= 1.0)


class RowBuilder:
    """Collects one quantity's comparisons over several states and keeps the worst entry.

    Args:
        quantity: the row's label; symbol: the entry's prefix (``"F_x"``, ``"dJ/dU"``).
    """

    def __init__(self, quantity: str, symbol: str):
        self.quantity, self.symbol = quantity, symbol
        self.states = 0
        self.worst: tuple[float, str, float, float] = (-1.0, "no entry", 0.0, 0.0)
        self.largest = 0.0

    def add(
        self,
        state: int,
        analytic: np.ndarray,
        fd: CentralDifference,
        tol: np.ndarray,
        outputs: list[str],
        inputs: list[str],
    ) -> None:
        """Compare ``analytic`` (m, n) with ``fd.D`` at state ``state``; ``outputs`` (m) and
        ``inputs`` (n) name the rows and columns (an empty output name for a scalar)."""
        A, D = np.atleast_2d(analytic), np.atleast_2d(fd.D)
        self.states += 1
        finite = np.isfinite(A) & np.isfinite(D)
        D_finite = np.abs(np.where(np.isfinite(D), D, 0.0))
        scale = float(D_finite.max()) if D_finite.size and D_finite.max() > 0 else 1.0
        err = np.where(finite, np.abs(A - D), np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(err == 0.0, 0.0, err / tol)
        i, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        self.largest = max(self.largest, float(err.max()) / scale)
        if ratio[i, j] > self.worst[0]:
            where = f"{entry(self.symbol, outputs[i], inputs[j])} at state {state}"
            self.worst = (float(ratio[i, j]), where, float(err[i, j]) / scale, float(tol[i, j]) / scale)

    def row(self) -> DerivativeRow:
        """The row of the worst entry seen."""
        ratio, where, error, tol = self.worst
        return DerivativeRow(self.quantity, where, error, tol, max(ratio, 0.0), self.largest, self.states)


@dataclass(frozen=True)
class DerivativeReport:
    """Every quantity checked on one robot (:func:`~nvc_pin.checks.check_derivatives`).

    Attributes:
        robot: the robot's name; nv, nu: its sizes; floating_base: whether it has a free flyer.
        seed, states, horizon, dt: the check's settings (``horizon`` steps of ``dt`` [s] for the
            gradients).
        rows: one :class:`DerivativeRow` per quantity.
        skipped: the paths that were not checked, each with why (e.g. a compiled module that did
            not build).
        seconds: the wall time of the whole check [s].
        notes: what else a reader should know (a step ``dt`` smaller than the one asked for).
    """

    robot: str
    nv: int
    nu: int
    floating_base: bool
    seed: int
    states: int
    horizon: int
    dt: float
    rows: tuple[DerivativeRow, ...]
    skipped: tuple[str, ...] = ()
    seconds: float = 0.0
    notes: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        """Whether every row passed."""
        return all(r.passed for r in self.rows)

    def failures(self) -> list[DerivativeRow]:
        """The rows that failed, worst first."""
        return sorted((r for r in self.rows if not r.passed), key=lambda r: -r.ratio)

    @property
    def worst(self) -> DerivativeRow | None:
        """The row with the largest ``err / tol``."""
        return max(self.rows, key=lambda r: r.ratio, default=None)

    def format(self) -> str:
        """A table of the rows, a legend and the verdict."""
        base = "floating base" if self.floating_base else "fixed base"
        head = (
            f"check-derivatives {self.robot}: nv={self.nv} nu={self.nu}, {base}, seed {self.seed}, "
            f"{self.states} states, gradients over {self.horizon} steps of {self.dt:g} s"
        )
        table = [("quantity", "worst entry (largest err/tol)", "rel. error", "tolerance", "err/tol", "")]
        table += [
            (
                r.quantity,
                r.where,
                f"{r.error:.1e}",
                f"{r.tolerance:.1e}",
                f"{r.ratio:.3g}",
                "ok" if r.passed else "FAIL",
            )
            for r in self.rows
        ]
        widths = [max(len(line[c]) for line in table) for c in range(len(table[0]))]
        lines = [head] + ["  ".join(cell.ljust(w) for cell, w in zip(line, widths)).rstrip() for line in table]
        lines += [f"  not checked: {s}" for s in self.skipped] + [f"  note: {n}" for n in self.notes]
        lines.append(
            f"rel. error: |analytic - central difference| over the quantity's largest entry; tolerance: "
            f"{SAFETY:g} x (Richardson truncation estimate + rounding floor) at that entry, same scale"
        )
        worst = self.worst
        if self.passed:
            tail = f", worst err/tol {worst.ratio:.3g} ({worst.quantity})" if worst else ""
            lines.append(f"result: PASS, {len(self.rows)} quantities{tail}; {self.seconds:.1f} s")
        else:
            bad = self.failures()
            lines.append(
                f"result: FAIL, {len(bad)} of {len(self.rows)} quantities: "
                + "; ".join(f"{r.quantity} at {r.where} (err/tol {r.ratio:.3g})" for r in bad)
            )
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready: the settings, ``passed`` and every row (with its ``passed``)."""
        out = asdict(self)
        out["passed"] = self.passed
        out["rows"] = [{**asdict(r), "passed": r.passed} for r in self.rows]
        out["skipped"], out["notes"] = list(self.skipped), list(self.notes)
        return out

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text (an infinite ratio, a non-finite entry's, is written as a string)."""
        return json.dumps(_strings_for_inf(self.to_dict()), indent=2, allow_nan=False)


def _strings_for_inf(obj):
    """``obj`` with non-finite floats as strings (JSON has no infinity)."""
    if isinstance(obj, dict):
        return {k: _strings_for_inf(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_strings_for_inf(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return str(obj)
    return obj
