"""CMA-ES through the ``cma`` package (pycma 4.x).

Sources: N. Hansen, "The CMA evolution strategy: a comparing review", in *Towards a New
Evolutionary Computation*, Springer 2006; N. Hansen and A. Ostermeier, Evolutionary Computation
9(2), 2001; Fig. 4, eq. 9–14 and Table 2 of the paper this project reproduces.

Defaults: every strategy parameter is pycma's default for the dimension, i.e. Table 2
(``λ = 4 + ⌊3 ln D⌋``, ``μ = ⌊λ/2⌋``, logarithmic weights, ...); ``popsize`` may override λ.
``sigma0=0.5`` as a fraction of the box half-width (float or ``(D,)``; on the normalised box
``[-1, 1]^D`` it is the paper's σ(0) = 0.5). The mean starts at ``x0``.

* **Randomness**: pycma draws its normal numbers through the ``randn`` option, here bound to the
  optimizer's :class:`numpy.random.Generator`; pycma's ``seed`` option is set to NaN because a
  seed would make pycma reseed and then use the *global* ``np.random`` state.
* **Quiet**: ``verbose=-9``, ``verb_log=0``, ``verb_disp=0``: no output, no log files.
* **Bounds**: pycma's ``BoundTransform`` boundary handler with the box as ``bounds``.
* **Budget**: a generation is told to pycma only when complete; when the budget ends inside a
  generation only part of it is asked (those rows count for the best-so-far). If pycma's own
  termination criteria fire before the budget is spent (for example ``tolfun`` after
  convergence), the strategy restarts from the best point so far with ``sigma0`` and the same λ;
  :attr:`CMAES.restarts` records pycma's reasons.
* **Invalid losses** are told to pycma as ``worst finite loss of the generation + max(1, |worst|)``
  (all-invalid generations as 0), which ranks them last.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from optimizers.base import GenerationalOptimizer

__all__ = ["CMAES"]


class _GeneratorRandn:
    """Picklable ``randn(*shape)`` for pycma, drawing from a numpy Generator."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


class CMAES(GenerationalOptimizer):
    """CMA-ES (pycma) with the paper's defaults (see the module docstring).

    Args:
        sigma0: initial step size, fraction of the box half-width (default 0.5).
        popsize: λ (default pycma's / Table 2: ``4 + ⌊3 ln D⌋``).
        cma_options: further pycma options (``cma.CMAOptions``), for experts.

    Attributes:
        sigma: pycma's current step size (settable).
        es: the ``cma.CMAEvolutionStrategy``.
        restarts: pycma's stop reasons at each restart.
    """

    name = "cmaes"

    def __init__(
        self,
        dim: int | None = None,
        *,
        sigma0: float | Sequence[float] = 0.5,
        popsize: int | None = None,
        cma_options: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(dim, **kwargs)
        s = np.broadcast_to(np.asarray(sigma0, dtype=np.float64), (self.dim,)).copy()
        if np.any(~np.isfinite(s)) or np.any(s <= 0):
            raise ValueError("sigma0 must be > 0 (fraction of the box half-width)")
        if popsize is not None and (int(popsize) != popsize or popsize < 2):
            raise ValueError(f"popsize must be an int >= 2, got {popsize!r}")
        self.sigma0 = s
        self.popsize = None if popsize is None else int(popsize)
        self.cma_options = dict(cma_options or {})
        self.restarts: list[dict[str, Any]] = []
        self._solutions: list[np.ndarray] | None = None
        self.es = self._new_es(self.x0)

    def _new_es(self, mean: np.ndarray) -> Any:
        import cma

        scale = float(self.sigma0.max())
        stds = self.sigma0 * self.halfwidth / scale
        opts: dict[str, Any] = {
            "seed": float("nan"),
            "randn": _GeneratorRandn(self._rng),
            "bounds": [self.lower.tolist(), self.upper.tolist()],
            "BoundaryHandler": cma.BoundTransform,
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "maxfevals": float("inf"),
        }
        if not np.allclose(stds, 1.0):
            opts["CMA_stds"] = stds.tolist()
        if self.popsize is not None:
            opts["popsize"] = self.popsize
        opts.update(self.cma_options)
        return cma.CMAEvolutionStrategy(np.array(mean, dtype=np.float64), scale, opts)

    @property
    def sigma(self) -> float:
        """pycma's step size σ (settable, > 0)."""
        return float(self.es.sigma)

    @sigma.setter
    def sigma(self, value: float) -> None:
        if not float(value) > 0:
            raise ValueError(f"sigma must be > 0, got {value}")
        self.es.sigma = float(value)

    def _sample_generation(self) -> np.ndarray:
        reasons = dict(self.es.stop())
        if reasons:
            self.restarts.append(reasons)
            self.es = self._new_es(np.clip(self._xbest, self.lower, self.upper))
        self._solutions = self.es.ask()
        return np.array(self._solutions, dtype=np.float64)

    def _update(self, x: np.ndarray, losses: np.ndarray) -> None:
        f = np.asarray(losses, dtype=np.float64)
        finite = np.isfinite(f)
        if not finite.all():
            worst = float(f[finite].max()) if finite.any() else 0.0
            f = np.where(finite, f, worst + max(1.0, abs(worst)) if finite.any() else 0.0)
        self.es.tell(self._solutions, f.tolist())
        self._solutions = None
