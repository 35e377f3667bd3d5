"""The initial distribution of DE, PSO and random search: the ``init`` / ``spread0`` options.

``init`` is ``"uniform"`` or ``"gaussian"``, ``spread0`` a spread in box half-widths (a float or
one per dimension, ``None``: the whole box); :mod:`optimizers.optimizer` says what the resulting
distribution is. :class:`InitialDistribution` validates the two options once for the algorithms
that share them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from optimizers.checks import as_choice, as_spread
from optimizers.optimizer import Optimizer

__all__ = ["InitialDistribution", "initial_shape", "nominal_spread", "population_spread"]


def initial_shape(init: str | None, spread0: Any, dim: int) -> tuple[str, np.ndarray | None]:
    """Resolve the ``init`` / ``spread0`` options of DE and PSO into ``(init, spread0)``.

    ``init=None`` (default): ``"uniform"`` if ``spread0`` is ``None`` (the whole box), else
    ``"gaussian"``. ``"gaussian"`` needs a ``spread0``.
    """
    spread = None if spread0 is None else as_spread("spread0", spread0, dim)
    if init is None:
        return ("uniform" if spread is None else "gaussian"), spread
    init = as_choice("init", init, ("uniform", "gaussian"))
    if init == "gaussian" and spread is None:
        raise ValueError("init='gaussian' needs spread0= (its std in box half-widths)")
    return init, spread


def population_spread(pop: np.ndarray, halfwidth: np.ndarray) -> float:
    """Mean per-dimension std of an ``(N, D)`` population in half-widths."""
    return float(np.mean(pop.std(axis=0) / halfwidth))


def nominal_spread(init: str, spread0: np.ndarray | None) -> float:
    """The spread (half-widths) of an initial distribution: its std per dimension, averaged."""
    if spread0 is None:
        return float(1.0 / np.sqrt(3.0))
    s = float(np.mean(spread0))
    return s if init == "gaussian" else s / float(np.sqrt(3.0))


class InitialDistribution(Optimizer):
    """Mixin of the optimizers that take ``init`` and ``spread0`` (resolved by :func:`initial_shape`).

    List it before the algorithm's base class (``class PSO(InitialDistribution,
    GenerationalOptimizer)``); it passes every other keyword on.

    Args:
        spread0: ``None`` (the whole box) or the spread around ``x0`` in half-widths.
        init: ``None`` (the class's ``default_init``, else as :func:`initial_shape` says),
            ``"uniform"`` or ``"gaussian"`` (needs ``spread0``).

    Attributes:
        default_init: what ``init=None`` means (class attribute; ``None``: the rule of
            :func:`initial_shape`).
        init, spread0: the resolved options (``spread0``: ``(D,)`` or ``None``).
    """

    default_init: ClassVar[str | None] = None

    def __init__(
        self,
        dim: int | None = None,
        *,
        spread0: float | Sequence[float] | None = None,
        init: str | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(dim, **kwargs)
        self.init, self.spread0 = initial_shape(
            self.default_init if init is None else init, spread0, self.dim
        )

    def _sample_initial(self, n: int, centre: np.ndarray) -> np.ndarray:
        """``(n, D)`` draws of the initial distribution around ``(D,)`` ``centre``."""
        return self._initial_cloud(n, centre, self.spread0, self.init)

    def _initial_spread(self) -> float:
        """The initial distribution's spread in half-widths (see :func:`nominal_spread`)."""
        return nominal_spread(self.init, self.spread0)
