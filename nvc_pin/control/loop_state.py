"""What a receding-horizon controller carries from one control step to the next, as named arrays.

:meth:`~nvc_pin.control.base.RecedingHorizonController.snapshot` returns a
:data:`LoopState`: the plan, whether a step has run, and each controller's own memory (NVC's step
memory and its feedback rollout's nominal and gains, iLQR's regularisation, the conjugate
gradient's last direction, SAC's last action). ``restore`` puts it back, on the same controller or
on a fresh one with the same settings, so that a run continues from the middle as if it had not
been interrupted (a replay, a saved ``.npz``, a check of one control update from a recorded state).

Entries are numpy arrays (scalars as 0-d arrays), so that a state saves with ``np.savez`` under a
prefix and loads back as it was. An entry that has no value yet (no nominal before the first
update) is absent.
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping

import numpy as np
import numpy.typing as npt

from ..exceptions import InvalidParameter, NonFiniteError, ShapeError

#: name -> array: one controller's memory between control steps
LoopState = dict[str, np.ndarray]


def take(state: MutableMapping[str, npt.ArrayLike], key: str, shape: tuple[int, ...], *, optional: bool = False,
         owner: str = "controller") -> np.ndarray | None:
    """Remove ``key`` from ``state`` and return it as a finite float array of ``shape`` (a copy).

    Args:
        state: what :meth:`snapshot` returned (entries are consumed).
        key: the entry; shape: its shape (``()`` for a number).
        optional: ``None`` when the entry is absent (else absence is an error).
        owner: the class whose state this is (for the messages).

    Raises:
        InvalidParameter: a required entry is absent.
        ShapeError: the entry has another shape; NonFiniteError: NaN or inf in it.
    """
    if key not in state:
        if optional:
            return None
        raise InvalidParameter(f"{owner} state", sorted(state), f"an entry {key!r} of shape {shape}")
    what = f"{owner} state {key!r}"
    try:
        value = np.array(state.pop(key), dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(what, (), f"a numeric array of shape {shape} ({exc})") from None
    if value.shape != tuple(shape):
        raise ShapeError(what, value.shape, str(tuple(shape)))
    if not np.all(np.isfinite(value)):
        raise NonFiniteError(what)
    return value


def copied(state: Mapping[str, npt.ArrayLike | None]) -> LoopState:
    """``state`` with each value copied into a numpy array; ``None`` values left out."""
    return {key: np.array(value, dtype=float) for key, value in state.items() if value is not None}


def with_prefix(prefix: str, state: Mapping[str, np.ndarray]) -> LoopState:
    """The entries of ``state`` under ``prefix + "."`` (a part's state inside its owner's)."""
    return {f"{prefix}.{key}": value for key, value in state.items()}


def split_prefix(prefix: str, state: MutableMapping[str, np.ndarray]) -> LoopState:
    """Remove the entries under ``prefix + "."`` from ``state``; returns them without the prefix."""
    head = f"{prefix}."
    keys = [key for key in state if key.startswith(head)]
    return {key[len(head):]: state.pop(key) for key in keys}
