"""Validation of optimizer options: one place that says what a valid option is.

Every function raises :class:`ValueError` naming the option, what was expected and what came.
Booleans are never accepted as numbers, strings never as numbers, complex numbers never as reals.
"""

from __future__ import annotations

import numbers
import operator
import reprlib
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["RngLike", "as_choice", "as_generator", "as_int", "as_real", "as_spread", "real_array"]

RngLike = np.random.Generator | int | None


def as_int(name: str, value: Any, *, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int in ``[low, high]``; ints (and numpy ints) only, never bools or floats."""
    if isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be an int, got the bool {value!r}")
    try:
        v = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an int, got {value!r} ({type(value).__name__})") from None
    if low is not None and v < low:
        raise ValueError(f"{name} must be an int >= {low}, got {v}")
    if high is not None and v > high:
        raise ValueError(f"{name} must be an int <= {high}, got {v}")
    return int(v)


def as_real(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """``value`` as a finite float in the interval ``low .. high`` (open ends on request)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    interval = f"{'(' if low_open else '['}{low if low is not None else '-inf'}, " + (
        f"{high if high is not None else 'inf'}{')' if high_open else ']'}"
    )
    if low is not None and (v < low or (low_open and v == low)):
        raise ValueError(f"{name} must be in {interval}, got {v}")
    if high is not None and (v > high or (high_open and v == high)):
        raise ValueError(f"{name} must be in {interval}, got {v}")
    return v


def as_spread(name: str, value: Any, dim: int, *, positive: bool = False) -> np.ndarray:
    """A float or ``(dim,)`` sequence of finite reals ``>= 0`` (``> 0`` if ``positive``) as a
    ``(dim,)`` float64 array."""
    if isinstance(value, str | bytes) or value is None:
        raise ValueError(f"{name} must be a number or a ({dim},) array of numbers, got {value!r}")
    a = np.asarray(value)
    if a.dtype.kind not in "iuf" or a.dtype == np.bool_:
        raise ValueError(
            f"{name} must be real numbers (a float or a ({dim},) array), got {value!r} "
            f"(dtype {a.dtype})"
        )
    a = a.astype(np.float64)
    try:
        a = np.broadcast_to(a, (dim,)).copy()
    except ValueError:
        raise ValueError(f"{name} must be a float or have shape ({dim},), got {a.shape}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    if positive and np.any(a <= 0):
        raise ValueError(f"{name} must be > 0 (fraction of the box half-width), got {a.tolist()}")
    if np.any(a < 0):
        raise ValueError(f"{name} must be >= 0 (fraction of the box half-width), got {a.tolist()}")
    return a


def as_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` if it is one of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}; got {value!r}")
    return value


def real_array(name: str, value: Any) -> np.ndarray:
    """``value`` as a float64 array of real numbers (no strings, bools, complex or objects)."""
    if isinstance(value, str | bytes):
        raise ValueError(f"{name} must be real numbers, got {reprlib.repr(value)}")
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be an array of real numbers: {err}") from None
    if a.dtype == object:
        items = a.reshape(-1).tolist()
        bad = [
            v
            for v in items
            if isinstance(v, bool | np.bool_)
            or not isinstance(v, int | float | np.integer | np.floating)
        ]
        if bad:
            raise ValueError(
                f"{name} must be real numbers, got {bad[0]!r} ({type(bad[0]).__name__})"
            )
        a = np.asarray(items, dtype=np.float64).reshape(a.shape)
    if a.dtype.kind not in "iuf" or a.dtype == np.bool_:
        raise ValueError(
            f"{name} must be real numbers, got {reprlib.repr(value)} (dtype {a.dtype})"
        )
    return a.astype(np.float64)


def as_generator(rng: RngLike) -> np.random.Generator:
    """Return ``rng`` if it is a Generator, else ``numpy.random.default_rng(rng)`` (int or None)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, int | np.integer) and not isinstance(rng, bool)):
        return np.random.default_rng(rng)
    raise ValueError(
        f"rng must be a numpy.random.Generator, an int seed or None; got {type(rng).__name__}"
    )
