"""Uniform random search: the floor every algorithm of the zoo must beat.

Each row is drawn independently and uniformly in the box. Default natural batch: ``batch_size=10``
(any ``n`` can be asked at any time). The estimate is the best row.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from optimizers.base import Optimizer

__all__ = ["RandomSearch"]


class RandomSearch(Optimizer):
    """Uniform random search in the box.

    Args:
        batch_size: rows returned by ``ask()`` without ``n`` (default 10).
    """

    name = "random"

    def __init__(self, dim: int | None = None, *, batch_size: int = 10, **kwargs: Any) -> None:
        super().__init__(dim, **kwargs)
        if int(batch_size) != batch_size or batch_size < 1:
            raise ValueError(f"batch_size must be an int >= 1, got {batch_size!r}")
        self._batch = int(batch_size)

    def _default_n(self) -> int:
        return self._batch

    def _ask(self, n: int) -> np.ndarray:
        return self._rng.uniform(self.lower, self.upper, size=(n, self.dim))

    def _tell(self, x: np.ndarray, losses: np.ndarray, tickets: np.ndarray) -> None:
        pass
