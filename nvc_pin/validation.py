"""Input normalisation at the public boundary: arrays of known shape, finite entries."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .exceptions import InvalidParameter, NonFiniteError, ShapeError


def as_vector(value: npt.ArrayLike, size: int, what: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of ``size`` entries (scalars broadcast)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(what, (), f"a numeric vector of {size} entries ({exc})") from None
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    arr = arr.reshape(-1) if arr.ndim == 2 and 1 in arr.shape else arr
    if arr.shape != (size,):
        raise ShapeError(what, arr.shape, f"({size},)")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(what)
    return arr.copy()


def as_array(value: npt.ArrayLike, shape: tuple[int, ...], what: str) -> np.ndarray:
    """Return ``value`` as a finite float array of exactly ``shape``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(what, (), f"a numeric array of shape {shape} ({exc})") from None
    if arr.shape != tuple(shape):
        raise ShapeError(what, arr.shape, str(tuple(shape)))
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(what)
    return np.array(arr, dtype=float, order="C")


def as_weight_matrix(value: npt.ArrayLike, size: int, what: str) -> np.ndarray:
    """A symmetric positive semi-definite ``size x size`` matrix from a scalar, diagonal or matrix."""
    from .exceptions import InvalidWeights

    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(what, (), f"a scalar, {size} diagonal entries or a {size}x{size} matrix ({exc})") from None
    if arr.ndim == 0:
        arr = np.eye(size) * float(arr)
    elif arr.ndim == 1:
        if arr.shape != (size,):
            raise ShapeError(what, arr.shape, f"a scalar, ({size},) diagonal or ({size}, {size}) matrix")
        arr = np.diag(arr)
    if arr.shape != (size, size):
        raise ShapeError(what, arr.shape, f"a scalar, ({size},) diagonal or ({size}, {size}) matrix")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(what)
    if not np.allclose(arr, arr.T, rtol=1e-10, atol=1e-12):
        raise InvalidWeights(f"{what} must be symmetric; got {arr.tolist()}")
    eig_min = float(np.linalg.eigvalsh(arr).min()) if size else 0.0
    if eig_min < -1e-10 * max(1.0, float(np.abs(arr).max(initial=0.0))):
        raise InvalidWeights(
            f"{what} must be positive semi-definite; its smallest eigenvalue is {eig_min:.3g}"
        )
    return np.array(0.5 * (arr + arr.T), order="C")


def positive_float(value: object, name: str, *, allow_zero: bool = False) -> float:
    """A finite float > 0 (or >= 0 with ``allow_zero``)."""
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidParameter(name, value, "a finite number") from None
    ok = np.isfinite(out) and (out >= 0.0 if allow_zero else out > 0.0)
    if not ok:
        raise InvalidParameter(name, value, "a finite number " + (">= 0" if allow_zero else "> 0"))
    return out


def check_count(name: str, value: object, minimum: int) -> int:
    """An integer ``>= minimum`` (an integral float is accepted)."""
    try:
        ok = int(value) == value and int(value) >= minimum  # type: ignore[call-overload]
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise InvalidParameter(name, value, f"an integer >= {minimum}")
    return int(value)  # type: ignore[call-overload]


def as_limit_vector(value: npt.ArrayLike, nu: int, what: str) -> np.ndarray:
    """Control limits as a float vector (nu,), a scalar broadcast to every input; +-inf
    allowed (unbounded), NaN and non-numbers rejected."""
    from .exceptions import InvalidLimits

    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidLimits(f"{what} must be numeric; got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(nu, float(arr))
    if arr.shape != (nu,):
        raise ShapeError(what, arr.shape, f"({nu},) or a scalar")
    if np.any(np.isnan(arr)):
        raise InvalidLimits(f"{what}={arr.tolist()} holds NaN; a limit is a number or +-inf")
    return arr.copy()


def as_positive_definite(value: npt.ArrayLike, size: int, what: str) -> np.ndarray:
    """A symmetric positive definite ``size x size`` matrix (scalar, diagonal or matrix)."""
    from .exceptions import InvalidWeights

    arr = as_weight_matrix(value, size, what)
    if np.linalg.eigvalsh(arr).min() <= 0:
        raise InvalidWeights(f"{what} must be positive definite; got {arr.tolist()}")
    return arr
