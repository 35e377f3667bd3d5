"""Blocks of DOF indices and budget splits, shared by PSAPF and the hierarchical wrapper."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["apportion", "as_blocks"]


def as_blocks(
    blocks: Any, dim: int, *, what: str = "blocks", overlap: bool = False
) -> list[np.ndarray]:
    """Validate a sequence of DOF index blocks: non-empty int arrays in ``[0, dim)``, each without
    a repeated index, and disjoint unless ``overlap`` (PSAPF may anneal a partition twice)."""
    if isinstance(blocks, str | bytes):
        raise ValueError(f"{what} must be a sequence of index arrays, got {blocks!r}")
    if isinstance(blocks, np.ndarray) and blocks.ndim == 1:
        blocks = [blocks]
    try:
        out = [np.asarray(b) for b in blocks]
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a sequence of index arrays, got {blocks!r}") from None
    if not out:
        raise ValueError(f"{what} must hold at least one block of DOF indices")
    seen: set[int] = set()
    for k, b in enumerate(out):
        if b.ndim != 1 or b.size == 0 or not np.issubdtype(b.dtype, np.integer):
            raise ValueError(f"{what}[{k}] must be a non-empty 1-D array of ints, got {b!r}")
        if b.min() < 0 or b.max() >= dim:
            raise ValueError(f"{what}[{k}] has indices outside [0, {dim}): {b.tolist()}")
        dup = set() if overlap else seen.intersection(b.tolist())
        if dup or len(set(b.tolist())) != b.size:
            raise ValueError(f"{what} must be disjoint; index {sorted(dup or b.tolist())} repeats")
        seen.update(b.tolist())
        out[k] = b.astype(np.int64)
    return out


def apportion(total: int, weights: Sequence[float]) -> list[int]:
    """Split the int ``total`` into ``len(weights)`` ints proportional to ``weights``.

    Largest-remainder rounding; ties go to the later parts. ``weights`` must be >= 0 with a
    positive sum.
    """
    try:
        w = np.asarray(weights, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"weights must be real numbers, got {weights!r}") from None
    if (
        isinstance(weights, str | bytes)
        or w.ndim != 1
        or w.size == 0
        or np.any(~np.isfinite(w))
        or np.any(w < 0)
        or w.sum() <= 0
    ):
        raise ValueError(f"weights must be >= 0 with a positive sum, got {weights!r}")
    exact = total * w / w.sum()
    out = np.floor(exact).astype(np.int64)
    rest = int(total - out.sum())
    frac = exact - out
    order = np.lexsort((-np.arange(w.size), -frac))  # largest fraction, then later index
    out[order[:rest]] += 1
    return out.tolist()
