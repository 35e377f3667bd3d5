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
  Sequential optimizers (nevergrad's ``no_parallelization``: NelderMead, Cobyla, SQP, BOBYQA, ...)
  run with the batch they support, 1: their default ``batch_size`` is 1, a larger one is a
  ValueError, and one row must be told before the next is asked (:attr:`askable`).
* Bounds (``boundary``): ``"clip"`` (default) and ``"reflect"`` give nevergrad the bounded
  ``ng.p.Array`` (nevergrad's own bounding: its default, "bouncing"), the zoo then clips /
  reflects as a last line of defence; ``"none"`` gives an unbounded Array (the box then only sets
  the mutation scale).
* Failures: an exception raised inside nevergrad while building is a ValueError (bad options);
  while asking or telling it becomes a :class:`NevergradError` naming the optimizer and carrying
  nevergrad's message; the zoo's bench
  records it as a failed run. Known case: ``ng:NGOpt`` at D = 10, budget 500 (nevergrad 1.0.12,
  numpy 2.4) picks a metamodel whose ``float(model.predict(...))`` gets a 1-element 1-D array,
  which numpy 2.4 refuses to convert; it cannot be avoided without patching nevergrad.
* Warm starts: not supported (``supports_warm_start = False``; :meth:`warm_state` is ``None``):
  nevergrad has no general way to hand an optimizer's state to a new problem. No knobs.
* Budget: nevergrad's ``budget`` is the zoo budget; the base class never asks more.
* Invalid losses are told as ``1e20`` (nevergrad clips anything from ``5e20`` on, warning).
* Global state: some nevergrad code paths touch the global ``np.random`` state; every call into
  nevergrad runs inside :func:`_global_numpy_state_kept`, which restores that state afterwards.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from optimizers.checks import as_int, as_spread
from optimizers.optimizer import Optimizer

__all__ = [
    "NevergradError",
    "NevergradOptimizer",
    "buildable_nevergrad_names",
    "nevergrad_factory",
    "nevergrad_names",
]

_BAD_LOSS = 1.0e20  # below nevergrad's 5e20 cap, which warns


@contextlib.contextmanager
def _global_numpy_state_kept() -> Iterator[None]:
    """Run a block and restore the global ``np.random`` state afterwards."""
    state = np.random.get_state()  # noqa: NPY002 - saved to be restored, never drawn from
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


class NevergradError(RuntimeError):
    """An exception raised inside nevergrad, named after the optimizer (``ng:<Name>``)."""


@contextlib.contextmanager
def _nevergrad_call(name: str, what: str) -> Iterator[None]:
    """Run a call into nevergrad; any exception becomes a :class:`NevergradError` (during
    ``construction``: a ValueError, the options being the likely cause)."""
    try:
        with _global_numpy_state_kept():
            yield
    except (ValueError, NevergradError):
        raise
    except Exception as err:
        kind = ValueError if what == "construction" else NevergradError
        raise kind(
            f"ng:{name} failed inside nevergrad during {what}: {type(err).__name__}: {err}"
        ) from err


def _ng() -> Any:
    """``import nevergrad`` (its first import draws from the global ``np.random`` state, which is
    restored)."""
    with _global_numpy_state_kept():
        import nevergrad

    return nevergrad


def nevergrad_names() -> list[str]:
    """Names usable after ``ng:``: the registry keys and the configurable families."""
    ng = _ng()

    fams = [
        n for n in dir(ng.families) if n[:1].isupper() and isinstance(getattr(ng.families, n), type)
    ]
    return sorted(set(ng.optimizers.registry) | set(fams))


@functools.cache
def buildable_nevergrad_names() -> tuple[str, ...]:
    """The names of :func:`nevergrad_names` that build with default options.

    Each is built once (per process, cached) on a tiny problem (``dim=2``, ``budget=4``) and
    asked and told one row; names that raise (families such as ``Chaining`` that need
    arguments, optimizers whose optional dependency is missing, ...) are left out.
    """
    import gc
    import sys
    import warnings

    ok = []
    hook = sys.unraisablehook
    # nevergrad's RecastOptimizer.__del__ raises on an optimizer whose construction failed: the
    # probe's garbage is collected with that noise silenced
    sys.unraisablehook = lambda _: None
    try:
        for n in nevergrad_names():
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    probe = NevergradOptimizer(n, 2, budget=4, rng=0)
                    x = probe.ask(1)
                    probe.tell(x, np.zeros(1))
            except Exception:  # a name that does not build is left out, by design
                continue
            finally:
                probe = None
            ok.append(n)
        gc.collect()
    finally:
        sys.unraisablehook = hook
    return tuple(ok)


def nevergrad_factory(name: str) -> tuple[Any, bool]:
    """``(factory, takes_options)`` for a nevergrad name; ValueError if unknown."""
    ng = _ng()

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
        batch_size: natural batch and nevergrad's ``num_workers`` (default 10; 1 for sequential
            optimizers, which accept no other).
        boundary: ``"clip"``, ``"reflect"`` or ``"none"`` (see the module docstring).
        sigma0: optional mutation scale, fraction of the box half-width (float or ``(D,)``).
        **options: constructor arguments of a nevergrad family (only for families).

    Attributes:
        ng_optimizer: the nevergrad optimizer.
    """

    name = "ng"
    supports_warm_start = False

    def __init__(
        self,
        optimizer: str,
        dim: int | None = None,
        *,
        batch_size: int | None = None,
        sigma0: float | Sequence[float] | None = None,
        lower: Any = None,
        upper: Any = None,
        budget: int,
        rng: Any = None,
        x0: Any = None,
        boundary: str = "clip",
        warm_start: Any = None,
        **options: Any,
    ) -> None:
        ng = _ng()

        super().__init__(
            dim, lower=lower, upper=upper, budget=budget, rng=rng, x0=x0, boundary=boundary,
            warm_start=warm_start,
        )  # fmt: skip
        if not isinstance(optimizer, str):
            raise ValueError(f"optimizer must be a nevergrad name, got {optimizer!r}")
        factory, takes_options = nevergrad_factory(optimizer)
        if options and not takes_options:
            raise ValueError(
                f"ng:{optimizer} takes no options (got {sorted(options)}); only batch_size and "
                "sigma0 — use a configurable family such as ng:ParametrizedCMA for options"
            )
        self.optimizer_name = optimizer
        sigma = None if sigma0 is None else as_spread("sigma0", sigma0, self.dim, positive=True)
        seed = int(self._rng.integers(2**32))
        with _nevergrad_call(optimizer, "construction"):
            if takes_options:
                factory = factory(**options)
        self.sequential = bool(getattr(factory, "no_parallelization", False))
        if batch_size is None:
            batch_size = 1 if self.sequential else 10
        self._batch = as_int("batch_size", batch_size, low=1)
        if self.sequential and self._batch != 1:
            raise ValueError(
                f"ng:{optimizer} is sequential (nevergrad's no_parallelization): batch_size must "
                f"be 1, got {self._batch}"
            )
        # ng.p.Array(lower=, upper=) touches np.random: _nevergrad_call restores it
        with _nevergrad_call(optimizer, "construction"):
            if self.boundary == "none":
                param = ng.p.Array(init=np.array(self.x0))
                param.set_mutation(sigma=(1.0 if sigma is None else sigma) * self.halfwidth)
            else:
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

    def _ask_limit(self) -> int | None:
        return 1 - self.pending if self.sequential else None

    def _ask(self, n: int) -> np.ndarray:
        with _nevergrad_call(self.optimizer_name, "ask()"):
            cands = [self.ng_optimizer.ask() for _ in range(n)]
        first = self._next_ticket
        for k, c in enumerate(cands):
            self._candidates[first + k] = c
        return np.stack([np.asarray(c.value, dtype=np.float64) for c in cands])

    def _tell(self, x: np.ndarray, losses: np.ndarray, tickets: np.ndarray) -> None:
        with _nevergrad_call(self.optimizer_name, "tell()"):
            for t, f in zip(tickets.tolist(), losses.tolist(), strict=True):
                loss = f if np.isfinite(f) else _BAD_LOSS
                self.ng_optimizer.tell(self._candidates.pop(t), loss)
