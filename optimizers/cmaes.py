"""CMA-ES through the ``cma`` package (pycma 4.x).

Sources: N. Hansen, "The CMA evolution strategy: a comparing review", in *Towards a New
Evolutionary Computation*, Springer 2006; N. Hansen and A. Ostermeier, Evolutionary Computation
9(2), 2001; Fig. 4, eq. 9–14 and Table 2 of the paper this project reproduces.

Defaults: every strategy parameter is pycma's default for the dimension, i.e. Table 2
(``λ = 4 + ⌊3 ln D⌋``, ``μ = ⌊λ/2⌋``, logarithmic weights, ...); ``popsize`` may override λ.
The mean starts at ``x0``.

* **Initial step size** ``sigma0`` is a fraction of the box half-width (float or ``(D,)``). The
  class default ``0.5`` is the zoo's generic default (a Gaussian of half the box around ``x0``),
  *not* the paper's value: the paper gives σ(0) = 0.5 rad as "the step size or standard
  deviation (search radius)" (§5.2), i.e. one search radius, which on the tracker's normalised
  box (one half-width = one search radius) is ``sigma0=1.0`` — the mocap tracker sets that.
  ``spread0`` is accepted as a synonym of ``sigma0`` (the generic name of the other algorithms);
  ``init`` may only be ``"gaussian"`` (CMA-ES samples a Gaussian; ``"uniform"`` is a ValueError).
* **Randomness**: pycma draws its normal numbers through the ``randn`` option, here bound to the
  optimizer's :class:`numpy.random.Generator`; pycma's ``seed`` option is set to NaN because a
  seed would make pycma reseed and then use the *global* ``np.random`` state.
* **Quiet**: ``verbose=-9``, ``verb_log=0``, ``verb_disp=0``: no output, no log files.
* **Bounds** (``boundary``): ``"clip"`` (default) maps each sample into the box with pycma's
  ``BoundTransform`` (its linear-quadratic box transformation; pycma learns from the samples,
  the mapped rows are evaluated), and caps each coordinate's std at a third of the box width,
  as pycma does with bounds (its ``maxstd_boundrange``; in 1-D pycma cannot apply that cap, so
  it is off there). The adapter applies that map to a whole generation at once (``_LinQuad``,
  pycma's steps in pycma's order) and hands pycma the same options and samples it would see
  with ``bounds`` set; with ``bounds``, ``BoundaryHandler``, ``maxstd`` or
  ``maxstd_boundrange`` among ``cma_options`` pycma handles the box itself. ``"reflect"`` and
  ``"none"`` run pycma *without* bounds: with ``"reflect"`` the rows handed out (and evaluated)
  are the samples' mirror images in the box, with ``"none"`` the samples themselves.
* **Strategy objects**: pycma's constructor parses its whole option table each time; a strategy
  built with the same arguments as an earlier one (start, σ, every option) is deep-copied from
  it instead, with the new optimizer's ``randn`` (``_StrategyCache``).
* **Budget**: a generation is told to pycma only when complete; when the budget ends inside a
  generation only part of it is asked (those rows count for the best-so-far). If pycma's own
  termination criteria fire before the budget is spent (for example ``tolfun`` after
  convergence), the strategy restarts from the best point so far with ``sigma0`` and the same λ;
  :attr:`CMAES.restarts` records pycma's reasons.
* **Invalid losses** are told to pycma as ``worst finite loss of the generation + max(1, |worst|)``
  (all-invalid generations as 0), which ranks them last.
* **Estimates**: :meth:`CMAES.recommend` is the best row told; :meth:`CMAES.mean` pycma's mean
  (bounded like a row).
* **Warm start**: :meth:`CMAES.warm_state` carries pycma's mean, σ, covariance matrix ``C``, the
  evolution paths ``p_c`` (``es.pc``) and ``p_σ`` (``es.adapt_sigma.ps``), and the diagonal
  scaling (``es.sigma_vec.scaling``, with its path ``es.pc2``). The next optimizer builds its
  ``CMAEvolutionStrategy`` at the carried mean (bounded into the box under ``"clip"``), then sets
  ``es.sigma``, ``es.sigma_vec``, ``es.sm.C`` followed by ``es.sm.update_now(-1)`` and
  ``es._updateBDfromSM()`` (the eigendecomposition; pycma's own ``_set_C_from`` does the same),
  ``es.pc``, ``es.pc2`` and ``es.adapt_sigma.ps``. Iteration counters and the budget start
  afresh; λ is the new optimizer's. A restart (pycma's termination) starts from ``sigma0`` again.
* **Knobs**: ``sigma`` (log scale, ``1e-4 .. 2`` half-widths). :meth:`CMAES.spread` is
  ``σ · sqrt(mean_i (sigma_vec_i² C_ii) / h_i²)``, i.e. σ·sqrt(mean eigenvalue of C) on the
  normalised box.
"""

from __future__ import annotations

import copy
import pickle
from collections import OrderedDict
from collections.abc import Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from optimizers.checks import as_choice, as_int, as_real, as_spread
from optimizers.generational import GenerationalOptimizer
from optimizers.warm import Knob, WarmState

__all__ = ["CMAES"]


class _GeneratorRandn:
    """Picklable ``randn(*shape)`` for pycma, drawing from a numpy Generator."""

    def __init__(self, rng: np.random.Generator | None) -> None:
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


class _StrategyCache:
    """Built ``CMAEvolutionStrategy`` objects to copy instead of building anew.

    pycma's constructor parses and ``eval``s its option table each time (most of its cost); a
    strategy deep-copied from one built with the *same* arguments (mean, σ, options: the key is
    all of them) is the same object, but for its ``randn``, which the copy takes from the new
    optimizer. A key is kept once it has been asked for twice (a restart's or a warm start's
    unique mean is not stored); the least recently used of ``size`` keys is dropped.
    """

    def __init__(self, size: int = 64) -> None:
        self.size = size
        self._built: OrderedDict[bytes, tuple[Any, _GeneratorRandn]] = OrderedDict()
        self._seen: OrderedDict[bytes, None] = OrderedDict()

    def make(self, mean: np.ndarray, sigma: float, opts: dict[str, Any], randn: _GeneratorRandn):
        import cma

        if "randn" in opts:  # a user's own generator: build as given
            return cma.CMAEvolutionStrategy(mean, sigma, opts)
        try:
            key = pickle.dumps((mean.tobytes(), mean.shape, sigma, sorted(opts.items())))
        except Exception:  # options a user gave that do not pickle: no cache for them
            key = None
        hit = None if key is None else self._built.get(key)
        if hit is None:
            if key is None or key not in self._seen:
                if key is not None:
                    self._remember(self._seen, key, None)
                return cma.CMAEvolutionStrategy(mean, sigma, {**opts, "randn": randn})
            placeholder = _GeneratorRandn(None)
            hit = (
                cma.CMAEvolutionStrategy(mean, sigma, {**opts, "randn": placeholder}),
                placeholder,
            )
            self._remember(self._built, key, hit)
        self._built.move_to_end(key)
        template, placeholder = hit
        return copy.deepcopy(template, memo={id(placeholder): randn})

    def _remember(self, table: OrderedDict, key: bytes, value: Any) -> None:
        table[key] = value
        table.move_to_end(key)
        while len(table) > self.size:
            table.popitem(last=False)


_STRATEGIES = _StrategyCache()

#: pycma's default ``maxstd_boundrange`` (``'1/3'``): with bounds, each coordinate's std is
#: capped at this fraction of the bound range.
_MAXSTD_BOUNDRANGE = 1 / 3
#: expert pycma options under which pycma handles the bounds itself, as given
_EXPERT_BOUNDS = frozenset({"bounds", "BoundaryHandler", "maxstd", "maxstd_boundrange"})


class _LinQuad:
    """pycma's ``BoxConstraintsLinQuadTransformation`` (what ``cma.BoundTransform`` maps a
    sample into the box with) applied to a whole ``(n, D)`` generation at once.

    pycma maps each row in a Python loop; this takes the same steps, in the same order, with
    the same operations on every coordinate (the shift into one period, the reflections, the
    quadratic margins), so the rows are the same to the last bit.
    """

    def __init__(self, tf: Any, dim: int) -> None:
        tf.initialize(dim)
        self.lb, self.ub = (
            np.asarray(tf._lb, dtype=np.float64),
            np.asarray(tf._ub, dtype=np.float64),
        )
        self.al, self.au = (
            np.asarray(tf._al, dtype=np.float64),
            np.asarray(tf._au, dtype=np.float64),
        )

    def __call__(self, y: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):  # infinite bounds: the unselected entries may be nan
            return self._map(np.array(y, dtype=np.float64))

    def _map(self, y: np.ndarray) -> np.ndarray:
        lb, ub, al, au = self.lb, self.ub, self.al, self.au
        far = (y < lb - 2 * al - (ub - lb) / 2.0) | (y > ub + 2 * au + (ub - lb) / 2.0)
        if far.any():
            r = 2 * (ub - lb + al + au)  # period
            s = lb - 2 * al - (ub - lb) / 2.0  # start
            y = np.where(far, y - r * ((y - s) // r), y)
        up = y > ub + au
        if up.any():
            y = np.where(up, y - 2 * (y - ub - au), y)
        low = y < lb - al
        if low.any():
            y = np.where(low, y + 2 * (lb - al - y), y)
        low = y < lb + al
        if low.any():
            y = np.where(low, lb + (y - (lb - al)) ** 2 / 4 / al, y)
        up = y > ub - au
        if up.any():
            y = np.where(up, ub - (y - (ub + au)) ** 2 / 4 / au, y)
        return y


class CMAES(GenerationalOptimizer):
    """CMA-ES (pycma) with the paper's strategy parameters (see the module docstring).

    Args:
        sigma0: initial step size, fraction of the box half-width (default 0.5, the zoo's
            generic default; the paper's σ(0) is 1.0 on the tracker's box).
        spread0: synonym of ``sigma0`` (give one of them).
        init: ``"gaussian"`` (the only initial distribution of CMA-ES).
        popsize: λ (default pycma's / Table 2: ``4 + ⌊3 ln D⌋``).
        cma_options: further pycma options (``cma.CMAOptions``), for experts.
        boundary, warm_start: see :class:`~optimizers.optimizer.Optimizer`.

    Attributes:
        sigma: pycma's current step size (settable).
        es: the ``cma.CMAEvolutionStrategy``.
        restarts: pycma's stop reasons at each restart.
    """

    name = "cmaes"
    supports_warm_start = True
    knobs = MappingProxyType(
        {
            "sigma": Knob(
                "sigma",
                1e-4,
                2.0,
                "log",
                "pycma's step size σ, in box half-widths (times CMA_stds)",
            )
        }
    )

    def __init__(
        self,
        dim: int | None = None,
        *,
        sigma0: float | Sequence[float] | None = None,
        spread0: float | Sequence[float] | None = None,
        init: str = "gaussian",
        popsize: int | None = None,
        cma_options: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(dim, **kwargs)
        if init == "uniform":
            raise ValueError(
                "CMA-ES samples a Gaussian: init='uniform' is not meaningful for cmaes "
                "(use init='gaussian' with sigma0= / spread0=)"
            )
        self.init = as_choice("init", init, ("gaussian",))
        if sigma0 is not None and spread0 is not None:
            raise ValueError("give sigma0= or spread0= (synonyms for CMA-ES), not both")
        given = sigma0 if sigma0 is not None else spread0
        name = "sigma0" if spread0 is None else "spread0"
        s = as_spread(name, 0.5 if given is None else given, self.dim, positive=True)
        if popsize is not None:
            popsize = as_int("popsize", popsize, low=2)
        if cma_options is not None and not isinstance(cma_options, dict):
            raise ValueError(f"cma_options must be a dict, got {type(cma_options).__name__}")
        self.sigma0 = s
        self.popsize = popsize
        self.cma_options = dict(cma_options or {})
        self.restarts: list[dict[str, Any]] = []
        self._solutions: list[np.ndarray] | None = None
        if self.warm_start is None:
            self.es = self._new_es(self.x0)
        else:
            self.es = self._warm_es(self.warm_start)

    def _new_es(self, mean: np.ndarray) -> Any:
        import cma

        scale = float(self.sigma0.max())
        stds = self.sigma0 * self.halfwidth / scale
        opts: dict[str, Any] = {
            "seed": float("nan"),
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "maxfevals": float("inf"),
        }
        start = np.array(mean, dtype=np.float64)
        self._repair = None
        if self.boundary == "clip":
            bounds = [self.lower.tolist(), self.upper.tolist()]
            if self.dim == 1:  # pycma cannot cap a 1-D std (its DiagonalDecoding needs D > 1)
                opts["maxstd"] = float("inf")
            if _EXPERT_BOUNDS.isdisjoint(self.cma_options):
                # pycma's BoundTransform, applied here to whole generations (module docstring)
                bt = cma.BoundTransform(bounds)
                self._repair = _LinQuad(bt.bounds_tf, self.dim)
                if self.dim > 1:
                    opts["maxstd"] = (
                        bt.get_bounds("upper", self.dim) - bt.get_bounds("lower", self.dim)
                    ) * _MAXSTD_BOUNDRANGE
                start = np.asarray(bt.inverse(start), dtype=np.float64)
            else:
                opts["bounds"] = bounds
                opts["BoundaryHandler"] = cma.BoundTransform
        if not np.allclose(stds, 1.0):
            opts["CMA_stds"] = stds.tolist()
        if self.popsize is not None:
            opts["popsize"] = self.popsize
        opts.update(self.cma_options)
        randn = _GeneratorRandn(self._rng)
        return _STRATEGIES.make(start, scale, opts, randn)

    def _warm_es(self, state: WarmState) -> Any:
        from cma.transformations import DiagonalDecoding

        d = self.dim
        mean = state.array("mean", (d,))
        sigma = float(state.array("sigma", ()))
        c = state.array("C", (d, d))
        if not sigma > 0:
            raise ValueError(f"corrupt WarmState for 'cmaes': sigma must be > 0, got {sigma}")
        if not np.allclose(c, c.T) or np.linalg.eigvalsh(0.5 * (c + c.T)).min() <= 0:
            raise ValueError("corrupt WarmState for 'cmaes': C must be symmetric positive definite")
        scaling = state.array("scaling", (d,))
        if np.any(scaling <= 0):
            raise ValueError("corrupt WarmState for 'cmaes': scaling must be > 0")
        pc, ps, pc2 = (state.array(k, (d,)) for k in ("pc", "ps", "pc2"))
        start = np.clip(mean, self.lower, self.upper) if self.boundary == "clip" else mean
        es = self._new_es(start)
        es.sigma = sigma
        es.sigma_vec = DiagonalDecoding(scaling.copy())
        es.sm.C = c.copy()
        es.sm.update_now(-1)
        es._updateBDfromSM()
        es.pc = pc.copy()
        es.pc2 = pc2.copy()
        if hasattr(es.adapt_sigma, "ps"):
            es.adapt_sigma.ps = ps.copy()
        return es

    @property
    def sigma(self) -> float:
        """pycma's step size σ (settable, > 0)."""
        return float(self.es.sigma)

    @sigma.setter
    def sigma(self, value: float) -> None:
        self.es.sigma = as_real("sigma", value, low=0.0, low_open=True)

    def mean(self) -> np.ndarray:
        """``(D,)`` pycma's mean (bounded like a row; unbounded under ``boundary="none"``)."""
        return self._bound(np.array(self.es.mean, dtype=np.float64)[None, :])[0]

    def spread(self) -> float:
        """``σ · sqrt(mean_i stds_i² / h_i²)`` with pycma's per-coordinate std (half-widths)."""
        stds = np.asarray(self.es.stds, dtype=np.float64) * np.ones(self.dim)
        return float(np.sqrt(np.mean((stds / self.halfwidth) ** 2)))

    def warm_state(self) -> WarmState:
        """Mean, σ, covariance, paths and diagonal scaling of pycma (see the module docstring)."""
        es, d = self.es, self.dim
        return WarmState(
            self.name,
            d,
            {
                "mean": np.array(es.mean, dtype=np.float64),
                "sigma": float(es.sigma),
                "C": np.array(es.sm.C, dtype=np.float64).reshape(d, d),
                "pc": np.array(es.pc, dtype=np.float64),
                "ps": np.array(getattr(es.adapt_sigma, "ps", np.zeros(d)), dtype=np.float64),
                "pc2": np.array(es.pc2, dtype=np.float64) * np.ones(d),
                "scaling": np.asarray(es.sigma_vec.scaling, dtype=np.float64) * np.ones(d),
            },
            positions=("mean",),
        )

    def _sample_generation(self) -> np.ndarray:
        reasons = dict(self.es.stop())
        if reasons:
            self.restarts.append(reasons)
            self.es = self._new_es(np.clip(self._xbest, self.lower, self.upper))
        self._solutions = self.es.ask()
        rows = np.array(self._solutions, dtype=np.float64)
        return rows if self._repair is None else self._repair(rows)

    def _update(self, x: np.ndarray, losses: np.ndarray) -> None:
        f = np.asarray(losses, dtype=np.float64)
        finite = np.isfinite(f)
        if not finite.all():
            worst = float(f[finite].max()) if finite.any() else 0.0
            f = np.where(finite, f, worst + max(1.0, abs(worst)) if finite.any() else 0.0)
        self.es.tell(self._solutions, f.tolist())
        self._solutions = None
