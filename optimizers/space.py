"""The search space: the box ``lower <= x <= upper`` and the ``boundary`` rule that keeps rows in it.

See :mod:`optimizers.optimizer` for what each ``boundary`` value means to an algorithm.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from optimizers.checks import as_int, real_array

__all__ = ["BOUNDARIES", "apply_boundary", "as_box", "reflect"]

#: the values of the ``boundary`` option (see :mod:`optimizers.optimizer`)
BOUNDARIES = ("clip", "reflect", "none")


def as_box(dim: int | None, lower: Any, upper: Any) -> tuple[np.ndarray, np.ndarray]:
    """Resolve ``dim`` / ``lower`` / ``upper`` into two ``(D,)`` float64 arrays."""
    if lower is None and upper is None:
        if dim is None:
            raise ValueError("give the search space: dim=D (box [-1, 1]^D) or lower= and upper=")
        d = as_int("dim", dim, low=1)
        return -np.ones(d), np.ones(d)
    if lower is None or upper is None:
        raise ValueError("give both lower= and upper= (or only dim= for the box [-1, 1]^D)")
    lo = real_array("lower", lower)
    hi = real_array("upper", upper)
    if dim is not None:
        d = as_int("dim", dim, low=1)
        try:
            lo = np.broadcast_to(lo, (d,)).copy()
            hi = np.broadcast_to(hi, (d,)).copy()
        except ValueError:
            raise ValueError(
                f"lower and upper must be floats or ({d},) arrays for dim={d}; "
                f"got shapes {lo.shape} and {hi.shape}"
            ) from None
    if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
        raise ValueError(
            f"lower and upper must be 1-D arrays of the same length D >= 1; "
            f"got shapes {lo.shape} and {hi.shape}"
        )
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("lower and upper must be finite")
    if np.any(hi <= lo):
        bad = np.flatnonzero(hi <= lo)
        raise ValueError(
            f"upper must be > lower in every dimension; not so at indices {bad.tolist()}"
        )
    return lo, hi


def reflect(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Mirror ``(n, D)`` rows at the walls of the box, repeatedly, until they are inside.

    Closed form of the repeated mirroring: a coordinate outside is folded with period
    ``2 (upper - lower)``; a final clip only absorbs rounding. Coordinates inside are returned
    unchanged (bitwise).
    """
    w = upper - lower
    y = np.mod(x - lower, 2.0 * w)
    y = np.where(y > w, 2.0 * w - y, y)
    inside = (x >= lower) & (x <= upper)
    return np.where(inside, x, np.clip(lower + y, lower, upper))


def apply_boundary(
    x: np.ndarray, lower: np.ndarray, upper: np.ndarray, boundary: str
) -> np.ndarray:
    """``(n, D)`` rows with the ``boundary`` rule applied (``+ 0.0`` turns -0.0 into 0.0)."""
    if boundary == "clip":  # np.clip's values, without its wrapper's checks
        return np.minimum(np.maximum(x, lower), upper) + 0.0
    if boundary == "reflect":
        return reflect(x, lower, upper) + 0.0
    return np.asarray(x, dtype=np.float64) + 0.0
