"""Summary statistics of per-step timings, the one helper every result and experiment uses."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def time_stats_ms(seconds: npt.ArrayLike | None) -> dict[str, float] | None:
    """``{"median", "p90", "max"}`` [ms] of per-step times given in seconds; NaN entries for an
    empty array, ``None`` for ``None`` (a time that was not measured)."""
    if seconds is None:
        return None
    c = np.asarray(seconds, dtype=float) * 1e3
    if c.size == 0:
        return {"median": float("nan"), "p90": float("nan"), "max": float("nan")}
    return {"median": float(np.median(c)), "p90": float(np.percentile(c, 90)), "max": float(c.max())}
