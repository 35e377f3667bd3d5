"""Any nevergrad optimizer as a zoo optimizer: registry name ``ng:<Name>``.

Source: J. Rapin and O. Teytaud, *Nevergrad – a gradient-free optimization platform*, 2018,
https://github.com/facebookresearch/nevergrad (version 1.0.x).

``<Name>`` is a key of ``nevergrad.optimizers.registry`` (``TwoPointsDE``, ``PSO``, ``CMA``,
``NGOpt``, ...; these take no options) or a configurable family of ``nevergrad.families``
(``ParametrizedCMA``, ``DifferentialEvolution``, ``ConfPSO``, ...; its constructor arguments are
the options, e.g. ``make("ng:ParametrizedCMA", ..., popsize=12)``).

* Parametrization: ``ng.p.Array(init=x0, lower=lower, upper=upper)`` (nevergrad's bounded
  array); ``sigma0`` (fraction of the half-width) sets its mutation scale, else nevergrad's
  default (a sixth of the range).
* Seeding: the parametrization's ``random_state`` (which nevergrad optimizers draw from) is a
  ``numpy.random.RandomState`` seeded from the Generator.
* Batches: ``num_workers = batch_size`` (default 10) and ``ask(n)`` asks nevergrad ``n`` times.
* Budget: nevergrad's ``budget`` is the zoo budget; the base class never asks more.
* Invalid losses are told as ``1e20`` (nevergrad clips anything from ``5e20`` on, warning).
* Global state: some nevergrad code paths touch the global ``np.random`` state; every call into
  nevergrad runs inside :func:`_global_numpy_state_kept`, which restores that state afterwards.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from optimizers.base import Optimizer

__all__ = ["NevergradOptimizer", "nevergrad_factory", "nevergrad_names"]

_BAD_LOSS = 1.0e20  # below nevergrad's 5e20 cap, which warns


@contextlib.contextmanager
def _global_numpy_state_kept() -> Iterator[None]:
    """Run a block and restore the global ``np.random`` state afterwards."""
    state = np.random.get_state()  # noqa: NPY002 - saved to be restored, never drawn from
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def nevergrad_names() -> list[str]:
    """Names usable after ``ng:``: the registry keys and the configurable families."""
    import nevergrad as ng

    fams = [
        n for n in dir(ng.families) if n[:1].isupper() and isinstance(getattr(ng.families, n), type)
    ]
    return sorted(set(ng.optimizers.registry) | set(fams))


def nevergrad_factory(name: str) -> tuple[Any, bool]:
    """``(factory, takes_options)`` for a nevergrad name; ValueError if unknown."""
    import nevergrad as ng

    if name in ng.optimizers.registry:
        return ng.optimizers.registry[name], False
    fam = getattr(ng.families, name, None)
    if isinstance(fam, type) and name[:1].isupper():
        return fam, True
    raise ValueError(f"unknown nevergrad optimizer {name!r}")


class NevergradOptimizer(Optimizer):
    """Adapter around a nevergrad optimizer (see the module docstring).

    Args:
        optimizer: nevergrad name (without ``ng:``).
        batch_size: natural batch and nevergrad's ``num_workers`` (default 10).
        sigma0: optional mutation scale, fraction of the box half-width (float or ``(D,)``).
        **options: constructor arguments of a nevergrad family (only for families).

    Attributes:
        ng_optimizer: the nevergrad optimizer.
    """

    name = "ng"

    def __init__(
        self,
        optimizer: str,
        dim: int | None = None,
        *,
        batch_size: int = 10,
        sigma0: float | Sequence[float] | None = None,
        lower: Any = None,
        upper: Any = None,
        budget: int,
        rng: Any = None,
        x0: Any = None,
        **options: Any,
    ) -> None:
        import nevergrad as ng

        super().__init__(dim, lower=lower, upper=upper, budget=budget, rng=rng, x0=x0)
        if int(batch_size) != batch_size or batch_size < 1:
            raise ValueError(f"batch_size must be an int >= 1, got {batch_size!r}")
        self._batch = int(batch_size)
        factory, takes_options = nevergrad_factory(optimizer)
        if options and not takes_options:
            raise ValueError(
                f"ng:{optimizer} takes no options (got {sorted(options)}); only batch_size and "
                "sigma0 — use a configurable family such as ng:ParametrizedCMA for options"
            )
        self.optimizer_name = optimizer
        sigma = None
        if sigma0 is not None:
            sigma = np.broadcast_to(np.asarray(sigma0, dtype=np.float64), (self.dim,))
            if np.any(~np.isfinite(sigma)) or np.any(sigma <= 0):
                raise ValueError("sigma0 must be > 0 (fraction of the box half-width)")
        seed = int(self._rng.integers(2**32))
        with _global_numpy_state_kept():  # ng.p.Array(lower=, upper=) touches np.random
            if takes_options:
                factory = factory(**options)
            param = ng.p.Array(
                init=np.array(self.x0), lower=np.array(self.lower), upper=np.array(self.upper)
            )
            if sigma is not None:
                param.set_mutation(sigma=sigma * self.halfwidth)
            param.random_state = np.random.RandomState(seed)
            self.ng_optimizer = factory(
                parametrization=param, budget=self.budget, num_workers=self._batch
            )
        self._candidates: dict[int, Any] = {}

    def _default_n(self) -> int:
        return self._batch

    def _ask(self, n: int) -> np.ndarray:
        with _global_numpy_state_kept():
            cands = [self.ng_optimizer.ask() for _ in range(n)]
        first = self._next_ticket
        for k, c in enumerate(cands):
            self._candidates[first + k] = c
        return np.stack([np.asarray(c.value, dtype=np.float64) for c in cands])

    def _tell(self, x: np.ndarray, losses: np.ndarray, tickets: np.ndarray) -> None:
        with _global_numpy_state_kept():
            for t, f in zip(tickets.tolist(), losses.tolist(), strict=True):
                loss = f if np.isfinite(f) else _BAD_LOSS
                self.ng_optimizer.tell(self._candidates.pop(t), loss)
