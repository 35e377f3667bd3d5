"""Uniform random search: the floor every algorithm of the zoo must beat.

Each row is drawn independently: by default uniformly over the whole box; with ``spread0`` (box
half-widths) uniformly in ``x0 ± spread0 · h`` intersected with the box, or, with
``init="gaussian"``, from ``x0 + spread0 · h · N(0, I)``. Default natural batch:
``batch_size=10`` (any ``n`` can be asked at any time). The estimate (:meth:`RandomSearch.recommend`)
and :meth:`RandomSearch.mean` are the best row. :meth:`RandomSearch.spread` is the sampling
distribution's mean per-dimension std in half-widths. No knobs.

Warm start: the state holds nothing but the centre (the best row); a warm-started random search
samples around the carried centre instead of ``x0`` (which only matters with ``spread0``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from optimizers.checks import as_int
from optimizers.initial import InitialDistribution
from optimizers.warm import WarmState

__all__ = ["RandomSearch"]


class RandomSearch(InitialDistribution):
    """Random search in the box (see the module docstring).

    Args:
        batch_size: rows returned by ``ask()`` without ``n`` (default 10).
        spread0: ``None`` (the whole box) or the sampling spread around ``x0`` in half-widths.
        init: ``None`` (``"uniform"``), ``"uniform"`` or ``"gaussian"`` (needs ``spread0``).
        boundary, warm_start: see :class:`~optimizers.optimizer.Optimizer`.
    """

    name = "random"
    supports_warm_start = True
    default_init = "uniform"

    def __init__(
        self,
        dim: int | None = None,
        *,
        batch_size: int = 10,
        **kwargs: Any,
    ) -> None:
        super().__init__(dim, **kwargs)
        self._batch = as_int("batch_size", batch_size, low=1)
        self._centre = np.array(self.x0)
        if self.warm_start is not None:
            self._centre = self.warm_start.array("centre", (self.dim,))

    def _default_n(self) -> int:
        return self._batch

    def _ask(self, n: int) -> np.ndarray:
        return self._sample_initial(n, self._centre)

    def _tell(self, x: np.ndarray, losses: np.ndarray, tickets: np.ndarray) -> None:
        pass

    def spread(self) -> float:
        """The sampling distribution's mean per-dimension std in half-widths."""
        return self._initial_spread()

    def warm_state(self) -> WarmState:
        """The centre: the best row so far (``x0`` before any valid loss)."""
        return WarmState(self.name, self.dim, {"centre": np.array(self._xbest)}, ("centre",))
