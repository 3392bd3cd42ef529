"""Input validation shared by the public API (private module)."""

from __future__ import annotations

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


def _brief(x: object, limit: int = 80) -> str:
    text = repr(x)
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
    if on_invalid not in ("raise", "nan"):
        raise InvalidInputError(f"on_invalid must be 'raise' or 'nan', got {on_invalid!r}")


#: Largest magnitude (rad) of an angle: beyond it sin and cos keep no digit of it.
MAX_ANGLE = 1e6


def check_flag(value: object, name: str) -> bool:
    """A true bool (``degrees="yes"`` or ``1`` is a mistake, not a yes)."""
    if not isinstance(value, bool | np.bool_):
        raise InvalidInputError(f"{name} must be True or False, got {_brief(value)}")
    return bool(value)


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
    if isinstance(x, str | bytes) or (isinstance(x, np.ndarray) and x.dtype.kind in "SUOb"):
        raise InvalidInputError(f"{name} must be numeric, got {_brief(x)}")
    if isinstance(x, list | tuple) and _has_bool_or_text(x):
        raise InvalidInputError(f"{name} must be numbers, got {_brief(x)} (a bool or a string "
                                "is not an angle)")
    if np.iscomplexobj(x):
        raise InvalidInputError(f"{name} must be real, got a complex value")
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be numeric, got {_brief(x)}") from exc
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
    arr = np.asarray(mode)
    if arr.dtype.kind not in "iub" and not (
        arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr))
    ):
        raise InvalidInputError(f"working_mode must be an integer in 0..7, got {mode!r}")
    arr = arr.astype(np.int64)
    bad = (arr < 0) | (arr > 7)
    if bad.any():
        raise InvalidInputError(
            f"working_mode must be in 0..7, got {arr[bad].ravel()[0]} at {_where(bad)}"
        )
    try:
        np.broadcast_shapes(arr.shape, batch_shape)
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
