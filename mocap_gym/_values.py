"""Strict conversion of values read from files to real numbers.

``np.asarray(x, dtype=float)`` turns ``True`` into 1.0, ``"0.5"`` into 0.5, ``None`` into NaN and
drops the imaginary part of a complex array with only a warning. Values read from calibration,
motion and sequence files go through :func:`real_array` instead, which refuses all of these with
a ``ValueError`` naming the field, what was expected and what came.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["integer", "real_array", "real_number"]

#: numpy dtype kinds accepted as real numbers: signed/unsigned integers and floats.
_REAL_KINDS = "iuf"


def _describe(value: Any) -> str:
    """A short ``repr`` of ``value`` for an error message."""
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def _bad_leaf(value: Any) -> Any | None:
    """The first element of a nested list/tuple that is not a real number, or None."""
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, list | tuple):
            stack.extend(reversed(v))
        elif isinstance(v, np.ndarray):
            if v.dtype.kind not in _REAL_KINDS:
                return v
        elif isinstance(v, bool | np.bool_) or not isinstance(
            v, int | float | np.integer | np.floating
        ):
            return v
    return None


def real_array(
    value: Any,
    what: str,
    shape: Sequence[int | None] | None = None,
    *,
    finite: bool = True,
    allow_nan: bool = False,
) -> NDArray[np.float64]:
    """``value`` as a float64 array, refusing anything that is not a real number.

    ``value``: a number, a nested list/tuple of numbers or a numeric ndarray. Booleans, complex
    numbers, strings, ``None`` and other objects raise ``ValueError`` naming ``what`` (e.g.
    ``"file.rig.json: camera 0 ('BW1'): field 'fc'"``). ``shape``: the required shape, ``None``
    entries match any length. ``finite``: refuse inf and NaN; ``allow_nan`` then lets NaN (an
    unknown value) through while still refusing inf.
    """
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in _REAL_KINDS:
            raise ValueError(
                f"{what} must be numeric (real numbers), got an array of dtype {value.dtype}"
            )
        arr = value.astype(np.float64)
    else:
        bad = _bad_leaf(value)
        if bad is not None:
            kind = "an array of dtype " + str(bad.dtype) if isinstance(bad, np.ndarray) else None
            raise ValueError(
                f"{what} must be numeric (real numbers), got {kind or type(bad).__name__ + ' ' + _describe(bad)}"
                + ("" if bad is value else f" in {_describe(value)}")
            )
        try:
            arr = np.array(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:  # ragged nesting
            raise ValueError(
                f"{what} must be numeric with a regular shape, got {_describe(value)}"
            ) from exc
    if shape is not None:
        want = tuple(shape)
        if arr.ndim != len(want) or any(
            w is not None and w != s for w, s in zip(want, arr.shape, strict=True)
        ):
            shown = "(" + ", ".join("N" if w is None else str(w) for w in want)
            shown += ",)" if len(want) == 1 else ")"
            raise ValueError(f"{what} must have shape {shown}, got shape {arr.shape}")
    if finite:
        bad_mask = np.isinf(arr) if allow_nan else ~np.isfinite(arr)
        if np.any(bad_mask):
            first = tuple(int(i) for i in np.argwhere(bad_mask)[0])
            allowed = "finite or NaN" if allow_nan else "finite"
            raise ValueError(
                f"{what} must be {allowed}, got {arr[first]} at index {first if first else '()'}"
            )
    return arr


def real_number(value: Any, what: str, *, positive: bool = False) -> float:
    """A finite real scalar (not a bool, string or complex); ``positive`` requires ``> 0``."""
    x = float(real_array(value, what, ()))
    if positive and not x > 0:
        raise ValueError(f"{what} must be positive, got {x}")
    return x


def integer(value: Any, what: str, minimum: int) -> int:
    """An integer argument ``>= minimum`` (not a bool, not a float such as 3.5 or 3.0)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{what} must be an integer >= {minimum}, got {value!r}")
    return int(value)
