"""Input validation shared by the public API (private module)."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InvalidInputError

OnInvalid = Literal["raise", "nan"]


def _where(mask: NDArray[np.bool_]) -> str:
    """Describe the first ``True`` element of a batch mask (``element (i, j)``)."""
    idx = tuple(int(i) for i in np.argwhere(mask)[0])
    count = int(np.count_nonzero(mask))
    more = f" (and {count - 1} more)" if count > 1 else ""
    if not idx:
        return "the input" + more
    return f"batch element {idx if len(idx) > 1 else idx[0]}{more}"


def brief(x: object, limit: int = 80) -> str:
    """``repr(x)`` shortened to ``limit`` characters (a 400-digit integer, a long string),
    or ``<type>`` where its ``repr`` fails (a hostile ``__repr__``)."""
    try:
        text = repr(x)
    except Exception:
        text = f"<{type(x).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _has_bool_or_text(x: list | tuple, depth: int = 0) -> bool:
    """A nested list holds a bool or a string (NumPy would take True for 1.0)."""
    for v in x:
        if isinstance(v, bool | np.bool_ | str | bytes):
            return True
        if isinstance(v, list | tuple) and depth < 8 and _has_bool_or_text(v, depth + 1):
            return True
    return False


def check_on_invalid(on_invalid: str) -> None:
    if not isinstance(on_invalid, str) or on_invalid not in ("raise", "nan"):
        raise InvalidInputError(f"on_invalid must be 'raise' or 'nan', got {brief(on_invalid)}")


#: Largest magnitude (rad) of an angle: beyond it sin and cos keep no digit of it.
MAX_ANGLE = 1e6


def check_flag(value: object, name: str) -> bool:
    """A true bool (``degrees="yes"`` or ``1`` is a mistake, not a yes)."""
    if not isinstance(value, bool | np.bool_):
        raise InvalidInputError(f"{name} must be True or False, got {brief(value)}")
    return bool(value)


def to_float_array(x: ArrayLike, name: str) -> NDArray[np.float64]:
    """``x`` as a float64 array, or an InvalidInputError: text, bools, objects, complex
    values, ragged lists and integers too large for a float are refused."""
    if isinstance(x, str | bytes) or x is None or isinstance(x, dict | set):
        raise InvalidInputError(f"{name} must be numeric, got {brief(x)}")
    if isinstance(x, list | tuple) and _has_bool_or_text(x):
        raise InvalidInputError(f"{name} must be numbers, got {brief(x)} (a bool or a string "
                                "is not a number)")
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInputError(f"{name} must be numeric, got {brief(x)}") from exc
    if raw.dtype.kind == "c":
        raise InvalidInputError(f"{name} must be real, got a complex value")
    if raw.dtype.kind not in "iuf":
        raise InvalidInputError(f"{name} must be numeric, got {brief(x)}")
    try:
        return np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInputError(f"{name} must be numeric, got {brief(x)}") from exc


def as_array(x: ArrayLike, name: str, shape: tuple[int, ...] = (), *,
             finite: bool = True) -> NDArray[np.float64]:
    """``x`` as a float64 array whose trailing dimensions are ``shape`` (leading: a batch).

    ``finite``: refuse NaN and inf.  The typed check of the public functions that
    take plain arrays (rotations, Jacobians): an InvalidInputError, never NumPy's.
    """
    arr = to_float_array(x, name)
    k = len(shape)
    if arr.ndim < k or (k and arr.shape[-k:] != shape):
        want = "(..., " + ", ".join(map(str, shape)) + ")" if k else "any shape"
        raise InvalidInputError(f"{name} must have shape {want}, got shape {arr.shape}")
    if finite and not np.isfinite(arr).all():
        raise InvalidInputError(f"{name} has a NaN or inf value")
    return arr


def check_choice(value: object, name: str, options: tuple[str, ...]) -> str:
    """One of the string ``options`` (an array or any other object is refused)."""
    if not isinstance(value, str) or value not in options:
        raise InvalidInputError(f"{name} must be one of {', '.join(map(repr, options))}, got "
                                f"{brief(value)}")
    return value


def check_number(value: object, name: str, *, positive: bool = False, nonneg: bool = False,
                 integer: bool = False, low: float | None = None,
                 high: float | None = None) -> float:
    """A finite real scalar (not a bool, not text); ``integer``: an int (or an integral
    float); the bounds inclusive."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer
                                                             | np.floating):
        raise InvalidInputError(f"{name} must be a number, got {brief(value)}")
    try:
        x = float(value)
    except OverflowError:
        raise InvalidInputError(f"{name} must be a finite number, got {brief(value)}") from None
    if not math.isfinite(x):
        raise InvalidInputError(f"{name} must be finite, got {brief(value)}")
    if integer and x != round(x):
        raise InvalidInputError(f"{name} must be an integer, got {brief(value)}")
    if (positive and not x > 0) or (nonneg and not x >= 0) or (low is not None and x < low) or (
            high is not None and x > high):
        span = ("> 0" if positive else ">= 0" if nonneg else
                f"in [{low:g}, {high:g}]" if low is not None and high is not None else
                f">= {low:g}" if low is not None else f"<= {high:g}")
        raise InvalidInputError(f"{name} must be {span}, got {brief(value)}")
    return x


def as_vectors(
    x: ArrayLike, name: str, *, size: int = 3, degrees: bool = False, angle: bool = True
) -> NDArray[np.float64]:
    """Return ``x`` as a float64 array of shape ``(..., size)`` with only finite values.

    Parameters
    ----------
    x : array_like, shape (..., size)
    name : str
        Argument name used in error messages.
    degrees : bool
        Convert from degrees to radians.
    angle : bool
        The values are angles: at most ``MAX_ANGLE`` rad in magnitude.
    """
    check_flag(degrees, "degrees")
    arr = to_float_array(x, name)
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise InvalidInputError(
            f"{name} must have shape (..., {size}), got shape {arr.shape}"
        )
    bad = ~np.isfinite(arr).all(axis=-1)
    if bad.any():
        raise InvalidInputError(f"{name} has a NaN or inf value at {_where(bad)}")
    if degrees:
        arr = np.deg2rad(arr)
    if angle:
        big = (np.abs(arr) > MAX_ANGLE).any(axis=-1)
        if big.any():
            raise InvalidInputError(f"{name} has an angle beyond +-{MAX_ANGLE:.0e} rad at "
                                    f"{_where(big)} (no digit of it survives in sin and cos)")
    return arr


def as_working_mode(mode: ArrayLike, batch_shape: tuple[int, ...]) -> NDArray[np.int64]:
    """Validate a working mode (int or integer array broadcastable to ``batch_shape``)."""
    if isinstance(mode, str | bytes) or mode is None:
        raise InvalidInputError(f"working_mode must be an integer in 0..7, got {brief(mode)}")
    try:
        arr = np.asarray(mode)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"working_mode must be an integer in 0..7, got "
                                f"{brief(mode)}") from None
    if arr.dtype.kind == "O":
        raise InvalidInputError(f"working_mode must be an integer in 0..7, got {brief(mode)}")
    if arr.dtype.kind not in "iu" and not (
        arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr))
        and np.all(np.abs(arr) < 2**31)
    ):
        raise InvalidInputError(f"working_mode must be an integer in 0..7, got {mode!r}")
    arr = arr.astype(np.int64)
    bad = (arr < 0) | (arr > 7)
    if bad.any():
        raise InvalidInputError(
            f"working_mode must be in 0..7, got {arr[bad].ravel()[0]} at {_where(bad)}"
        )
    try:
        if np.broadcast_shapes(arr.shape, batch_shape) != tuple(batch_shape):
            raise ValueError("it would widen the batch")
    except ValueError as exc:
        raise InvalidInputError(
            f"working_mode of shape {arr.shape} does not broadcast to the batch {batch_shape}"
        ) from exc
    return arr


def mode_bits(mode: ArrayLike) -> NDArray[np.float64]:
    """Branch bits (..., 3) of working modes (...): bit i set = leg i+1 on its second branch."""
    return ((np.asarray(mode)[..., None] >> np.arange(3)) & 1).astype(np.float64)


def fail_or_nan(
    out: NDArray[np.float64],
    bad: NDArray[np.bool_],
    on_invalid: str,
    exc_type: type[Exception],
    what: str,
) -> NDArray[np.float64]:
    """Raise ``exc_type`` naming the first bad element, or set bad rows to NaN."""
    if bad.any():
        if on_invalid == "raise":
            raise exc_type(f"{what} at {_where(bad)}")
        out = np.array(out, copy=True)
        out[bad] = np.nan
    return out
