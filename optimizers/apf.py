"""Annealed particle filter (APF) as an ask/tell optimizer.

Source: J. Deutscher and I. Reid, "Articulated body motion capture by stochastic search",
IJCV 61(2), 2005; as used (Fig. 3, eq. 6–8) in the paper this project reproduces.

One run (one frame of tracking) is ``L`` annealing layers of ``N`` particles each. Layer ``l``:

1. select ``N`` particles with replacement by the weights of layer ``l-1``;
2. propagate: add zero-mean Gaussian noise ``B ~ N(0, noise_scale · Σ + (min_spread · h)²)``,
   ``Σ`` the weighted covariance of the particles of layer ``l-1`` (eq. 6), ``h`` the box
   half-width; the floor ``min_spread`` keeps the noise from collapsing to zero;
3. evaluate, weight ``π_i = (1 - f_i)^β_l`` (``weighting="power"``, the paper's, for losses in
   ``[0, 1]``) or ``π_i = exp(-β_l (f_i - min f))`` (``weighting="boltzmann"``, any losses),
   normalise, and choose ``β_l`` so that the survival rate ``δ = 1 / (N Σ π_i²)`` (eq. 7) equals
   :attr:`APF.survival_rate` (eq. 8, solved by Brent's method on ``log β``).

The first layer has no previous layer: its particles are ``x0 + spread0 · h · N(0, I)``
(``init="gaussian"``, the default) or uniform in ``x0 ± spread0 · h`` intersected with the box
(``init="uniform"``). The estimate (:meth:`APF.recommend`) and :meth:`APF.mean` are the weighted
mean of the last completed layer.

Warm start (the paper's Fig. 3: particles carried from frame to frame): :meth:`APF.warm_state`
holds the last completed layer's particles and weights; an APF built from it starts from them
instead of the single particle ``x0``: its first layer resamples them by their weights and
diffuses them by ``spread0`` as above (for PSAPF: the first layer of each partition diffuses
that partition's DOF; DOF in no partition keep their carried values).

Two named variants follow the authors' C++ code (``eyeguas/mmocap``,
``src/algorithms/ann/annealedpfparallel.cpp``; see ``docs/protocols.md``):

* ``beta_rule="lagged_search"``: the first layer of a run (of each partition, for PSAPF) weights
  with ``β = 1``; every later layer uses the ``β`` fitted on the *previous* layer's losses by
  :func:`lagged_beta_search` (steps of 10 from the previous ``β``, reversed and halved on a worse
  survival rate, stopping within 0.1 of the target). The default, ``"exact"``, solves eq. 8 on
  the layer's own losses.
* ``diffusion="capped_moments"``: after the first layer, each coordinate is diffused by its own
  std ``s_j = clip(10 · E[a_j²] / D_m − (E[a_j] / D_m)², 0, c_j)`` instead of eq. 6, with
  ``a = moment_unit · (x − moment_origin)`` the coordinate in the code's units (rad, m) about
  its zero, ``E`` the weighted mean over the resampled particles (weighted again by their
  weights), ``D_m = moment_dim`` (the code's particle size: 51) and the cap ``c`` the first
  layer's noise (``spread0``). It is the code's "variance" used as a standard deviation, so a
  coordinate far from zero (``|a| > sqrt(c · D_m / 10)``) is diffused by the cap, one near zero
  by about ``10 a² / D_m``. ``noise_scale`` and ``min_spread`` do not enter it.

Knobs: ``survival_rate`` (``0.05 .. 0.95``). :meth:`APF.spread`: the particles' mean
per-dimension standard deviation (unweighted) in half-widths.

Defaults: ``layers=10`` (L), ``particles = budget // layers`` (N; the remainder of the budget goes
one particle each to the last layers, so the budget is spent exactly), ``survival_rate=0.5``,
``noise_scale=0.5`` (the classic shrink of the particle covariance; Deutscher & Reid tie it to
the survival rate α = 0.5), ``min_spread=1e-3``, ``spread0=0.5`` (as CMA-ES's σ0).

Invalid (NaN/inf) losses get weight 0. If a layer has no valid loss its weights are uniform.
Particles leaving the box are treated by the ``boundary`` option (default: clipped onto it).

Behaviour in high dimension (not tuned away): a survival rate of 0.5 is one budget of weight
degeneracy shared by all dimensions, so in D = 39 each dimension's variance shrinks by only a
few per cent per layer while the diffusion adds ``noise_scale`` of it back: the APF anneals
slowly in high dimension (measured in ``docs/optimizers.md``), which is what partitioning
(PSAPF) and the paper's evolutionary alternatives address.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import MappingProxyType
from typing import Any

import numpy as np
from numba import njit
from scipy.optimize import brentq

from optimizers.checks import as_choice, as_int, as_real, as_spread, real_array
from optimizers.generational import GenerationalOptimizer
from optimizers.initial import nominal_spread, population_spread
from optimizers.warm import Knob, WarmState

__all__ = ["APF", "BETA_RULES", "DIFFUSIONS", "find_beta", "lagged_beta_search", "survival_rate_of"]

#: how each layer's β is chosen: eq. 8 on the layer's own losses, or the authors' code's rule
BETA_RULES = ("exact", "lagged_search")
#: how particles are diffused after a run's first layer: eq. 6, or the authors' code's rule
DIFFUSIONS = ("covariance", "capped_moments")


def survival_rate_of(weights: np.ndarray) -> float:
    """Survival rate ``δ = 1 / (N Σ π_i²)`` (eq. 7) of ``(N,)`` non-negative weights."""
    w = np.asarray(weights, dtype=np.float64)
    s = w.sum()
    if s <= 0:
        return 0.0
    w = w / s
    return float(1.0 / (w.size * np.sum(w * w)))


def _weights(energies: np.ndarray, beta: float) -> np.ndarray:
    """Normalised ``exp(-β e)``, zero where ``e`` is inf; ``e >= 0`` with ``min e = 0``."""
    finite = np.isfinite(energies)
    w = np.where(finite, np.exp(-beta * np.where(finite, energies, 0.0)), 0.0)
    return w / w.sum()


@njit(cache=True, nogil=True, inline="always")
def _block_sum(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's sum of ``a[lo:lo + n]`` for ``n <= 128``: 8 running sums, combined in pairs."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    m = n - n % 8
    while i < m:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, nogil=True)
def _pairwise_sum(a: np.ndarray) -> float:
    """``a.sum()`` of a contiguous float64 array as numpy computes it (pairwise summation:
    halves, rounded down to a multiple of 8, until a block of at most 128), to the last bit.
    Written with an explicit stack (numba caches no recursive function)."""
    # (lo, n, state) frames; state 0: not split yet, 1: left half done
    los = np.empty(64, dtype=np.int64)
    ns = np.empty(64, dtype=np.int64)
    left = np.empty(64)
    state = np.zeros(64, dtype=np.int64)
    los[0], ns[0], state[0] = 0, a.size, 0
    top = 0
    result = 0.0
    while top >= 0:
        n = ns[top]
        if n <= 128:
            result = _block_sum(a, los[top], n)
            top -= 1
            # hand the result to the parent frame
            while top >= 0:
                if state[top] == 0:
                    left[top] = result
                    state[top] = 1
                    n2 = ns[top] // 2
                    n2 -= n2 % 8
                    los[top + 1], ns[top + 1], state[top + 1] = los[top] + n2, ns[top] - n2, 0
                    top += 1
                    break
                result = left[top] + result
                top -= 1
            continue
        n2 = n // 2
        n2 -= n2 % 8
        los[top + 1], ns[top + 1], state[top + 1] = los[top], n2, 0
        top += 1
    return result


@njit(cache=True, nogil=True)
def _survival_of_exp(x: np.ndarray, finite: np.ndarray) -> float:
    """``survival_rate_of(_weights(...))`` from ``x = exp(-β e)``: zero where ``e`` is inf,
    normalise, normalise again, ``1 / (N Σ w²)`` — numpy's operations in numpy's order."""
    n = x.size
    w = np.where(finite, x, 0.0)
    w = w / _pairwise_sum(w)
    s = _pairwise_sum(w)
    if s <= 0:
        return 0.0
    w = w / s
    return 1.0 / (n * _pairwise_sum(w * w))


def find_beta(energies: np.ndarray, survival_rate: float) -> float:
    """The ``β >= 0`` for which the weights ``exp(-β e_i)`` have the given survival rate (eq. 8).

    Args:
        energies: ``(N,)`` ``e_i = -log(1 - f_i)`` (power weighting) or ``f_i`` (Boltzmann);
            ``inf`` for invalid particles.
        survival_rate: target ``δ`` in ``(0, 1]``.

    Returns:
        ``β``; ``0`` if even ``β = 0`` gives ``δ <= survival_rate`` (few valid particles, or all
        energies equal), and the largest ``β`` tried if ties at the minimum keep ``δ`` above it.
    """
    e = np.asarray(energies, dtype=np.float64)
    finite = np.isfinite(e)
    if not finite.any():
        return 0.0
    e = np.where(finite, e - e[finite].min(), np.inf)
    scale = float(e[finite].max())
    if scale <= 0.0:
        return 0.0

    # survival_rate_of(_weights(e, β)), once per brentq iteration: numpy's exp (the same values
    # as in _weights), then the normalisations and sums compiled, in numpy's order (_pairwise_sum)
    zeroed = np.where(finite, e, 0.0)

    def gap(t: float) -> float:
        return _survival_of_exp(np.exp(-(np.exp(t) / scale) * zeroed), finite) - survival_rate

    lo, hi = -30.0, 40.0
    if gap(lo) <= 0.0:
        return 0.0
    if gap(hi) >= 0.0:
        return float(np.exp(hi) / scale)
    t = brentq(gap, lo, hi, xtol=1e-10, rtol=1e-12, maxiter=200)
    return float(np.exp(t) / scale)


def _survival_at(energies: np.ndarray, beta: float) -> float:
    """Survival rate of the weights ``exp(-β e)`` (``e`` inf: weight 0), for any real ``β``."""
    finite = np.isfinite(energies)
    if not finite.any():
        return 0.0
    lw = np.where(finite, -beta * np.where(finite, energies, 0.0), -np.inf)
    w = np.exp(lw - lw[finite].max())
    return survival_rate_of(w)


def lagged_beta_search(
    energies: np.ndarray,
    beta: float,
    survival_rate: float,
    *,
    step: float = 10.0,
    tolerance: float = 0.1,
    max_steps: int = 50,
) -> float:
    """The ``β`` the authors' code fits for the next layer (``annealedpfparallel.cpp``,
    ``getOptimalExp``), on this layer's ``(N,)`` energies ``e_i`` (weights ``exp(-β e_i)``).

    If the survival rate at ``beta`` is closer to the target than at ``beta + step``, ``beta`` is
    kept. Otherwise the search walks from ``beta + step`` by ``step``; a move that worsens the
    distance to the target reverses the direction and halves the step; it stops once the best
    distance is within ``tolerance`` or after ``max_steps`` moves, returning the best ``β`` seen.
    """
    e = np.asarray(energies, dtype=np.float64)

    def miss(b: float) -> float:
        return abs(_survival_at(e, b) - survival_rate)

    up = miss(beta + step)
    if miss(beta) < up:
        return float(beta)
    current = best = beta + step
    best_miss, sign = up, 1.0
    moves = 0
    while best_miss > tolerance and moves < max_steps:
        current += sign * step
        m = miss(current)
        if m > best_miss:
            sign, step = -sign, 0.5 * step
        elif m < best_miss:
            best_miss, best = m, current
        moves += 1
    return float(best)


def _split(total: int, parts: int, base: int | None = None) -> list[int]:
    """``parts`` sizes summing to ``total``: ``base`` each (default ``total // parts``), the rest
    spread one by one from the last part backwards."""
    b = total // parts if base is None else base
    sizes = [b] * parts
    rest = total - b * parts
    i = parts - 1
    while rest > 0:
        sizes[i] += 1
        rest -= 1
        i = i - 1 if i > 0 else parts - 1
    return sizes


class APF(GenerationalOptimizer):
    """Annealed particle filter (see the module docstring).

    Args:
        layers: annealing layers ``L`` (default 10).
        particles: particles per layer ``N`` (default ``budget // L``).
        survival_rate: target survival rate ``δ`` per layer (default 0.5).
        noise_scale: factor on the particle covariance in the propagation noise (default 0.5).
        min_spread: noise floor, fraction of the box half-width (default 1e-3).
        spread0: spread of the first layer around ``x0``, fraction of the half-width; float or
            ``(D,)`` (default 0.5).
        init: ``"gaussian"`` (default: std ``spread0``) or ``"uniform"`` (``x0 ± spread0``).
        weighting: ``"power"`` (``(1 - f)^β``, losses must be in ``[0, 1]``) or ``"boltzmann"``.
        beta_rule: ``"exact"`` (default, eq. 8) or ``"lagged_search"`` (see the module docstring).
        diffusion: ``"covariance"`` (default, eq. 6) or ``"capped_moments"`` (module docstring).
        moment_origin, moment_unit, moment_dim: the zero (box coordinates, float or ``(D,)``;
            default 0), the code's units per box unit (float or ``(D,)``, > 0; default 1) and
            ``D_m`` (default ``D``) of ``diffusion="capped_moments"``; only with it.
        boundary, warm_start: see :class:`~optimizers.optimizer.Optimizer`.

    Attributes:
        survival_rate: settable at any time; used for the next layer's ``β``.
        betas: ``β_l`` of each completed layer.
        layer_sizes: particles of every layer, summing to the budget.
    """

    name = "apf"
    supports_warm_start = True
    knobs = MappingProxyType(
        {
            "survival_rate": Knob(
                "survival_rate", 0.05, 0.95, "linear", "target survival rate δ of the next layers"
            )
        }
    )

    def __init__(
        self,
        dim: int | None = None,
        *,
        layers: int = 10,
        particles: int | None = None,
        survival_rate: float = 0.5,
        noise_scale: float = 0.5,
        min_spread: float = 1e-3,
        spread0: float | Sequence[float] = 0.5,
        init: str = "gaussian",
        weighting: str = "power",
        beta_rule: str = "exact",
        diffusion: str = "covariance",
        moment_origin: float | Sequence[float] | None = None,
        moment_unit: float | Sequence[float] | None = None,
        moment_dim: int | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(dim, **kwargs)
        self.beta_rule = as_choice("beta_rule", beta_rule, BETA_RULES)
        self.diffusion = as_choice("diffusion", diffusion, DIFFUSIONS)
        self._moments = self._moment_options(moment_origin, moment_unit, moment_dim)
        self._next_beta = 1.0
        self._blocks = self._partition_blocks()
        layers = as_int("layers", layers, low=1)
        stages = layers * len(self._blocks)
        if particles is None:
            if self.budget < stages:
                raise ValueError(
                    f"{type(self).__name__} needs budget >= {stages} (one particle per layer and "
                    f"partition); got budget={self.budget}: lower layers= or raise the budget"
                )
            sizes = _split(self.budget, stages)
        else:
            particles = as_int("particles", particles, low=1)
            if particles * stages > self.budget:
                raise ValueError(
                    f"particles={particles} × {stages} layers exceeds budget={self.budget}"
                )
            sizes = _split(self.budget, stages, particles)
        self.layer_sizes: tuple[int, ...] = tuple(sizes)
        # stage k works on block k // layers, its layer k % layers
        self._stage_block = [k // layers for k in range(stages)]
        self._stage_first = [k % layers == 0 for k in range(stages)]
        self.spread0 = as_spread("spread0", spread0, self.dim)
        self.init = as_choice("init", init, ("gaussian", "uniform"))
        self.noise_scale = as_real("noise_scale", noise_scale, low=0.0)
        self.min_spread = as_real("min_spread", min_spread, low=0.0)
        self.weighting = as_choice("weighting", weighting, ("power", "boltzmann"))
        self.layers = layers
        self.betas: list[float] = []
        self._particles = np.asarray(self.x0, dtype=np.float64)[None, :].copy()
        self._w = np.ones(1)
        if self.warm_start is not None:
            p = self.warm_start.array("particles", (None, self.dim))
            w = self.warm_start.array("weights", (p.shape[0],))
            if p.shape[0] < 1 or np.any(w < 0) or not w.sum() > 0:
                raise ValueError(
                    f"corrupt WarmState for {self.name!r}: weights must be >= 0 with a positive "
                    "sum, one per particle"
                )
            self._particles, self._w = p, w / w.sum()
        self.survival_rate = survival_rate

    def _partition_blocks(self) -> list[np.ndarray]:
        """The blocks of DOF indices, one APF run each in turn (APF: one block with every DOF)."""
        return [np.arange(self.dim)]

    def _moment_options(
        self, origin: Any, unit: Any, moment_dim: Any
    ) -> tuple[np.ndarray, np.ndarray, int] | None:
        """``(origin, unit, D_m)`` of ``diffusion="capped_moments"``; refused without it."""
        if self.diffusion != "capped_moments":
            given = [
                k
                for k, v in (
                    ("moment_origin", origin),
                    ("moment_unit", unit),
                    ("moment_dim", moment_dim),
                )
                if v is not None
            ]
            if given:
                raise ValueError(
                    f"{', '.join(given)} only apply to diffusion='capped_moments'; got "
                    f"diffusion={self.diffusion!r}"
                )
            return None
        if origin is None:
            o = np.zeros(self.dim)
        else:
            o = real_array("moment_origin", origin)
            try:
                o = np.broadcast_to(o, (self.dim,)).astype(np.float64)
            except ValueError:
                raise ValueError(
                    f"moment_origin must be a float or have shape ({self.dim},), got {o.shape}"
                ) from None
            if not np.all(np.isfinite(o)):
                raise ValueError(f"moment_origin must be finite, got {o.tolist()}")
        u = (
            np.ones(self.dim)
            if unit is None
            else as_spread("moment_unit", unit, self.dim, positive=True)
        )
        d = self.dim if moment_dim is None else as_int("moment_dim", moment_dim, low=1)
        return o, u, d

    def _moment_std(self, p: np.ndarray, w: np.ndarray, block: np.ndarray) -> np.ndarray:
        """``(k,)`` the diffusion std (box units) of ``diffusion="capped_moments"`` over ``block``
        from the resampled particles ``p`` ``(n, k)`` and their weights ``w`` ``(n,)``."""
        assert self._moments is not None
        origin, unit, d = self._moments
        u = unit[block]
        a = u * (p - origin[block])
        total = w.sum()
        w = w / total if total > 0 else np.full(w.size, 1.0 / w.size)
        m1, m2 = w @ a, w @ (a * a)
        cap = self.spread0[block] * self.halfwidth[block] * u
        return np.clip(10.0 * m2 / d - (m1 / d) ** 2, 0.0, cap) / u

    @property
    def survival_rate(self) -> float:
        """Target survival rate ``δ`` in ``(0, 1]`` for the next layers' ``β``."""
        return self._survival_rate

    @survival_rate.setter
    def survival_rate(self, value: float) -> None:
        self._survival_rate = as_real("survival_rate", value, low=0.0, high=1.0, low_open=True)

    @property
    def weights(self) -> np.ndarray:
        """``(N,)`` normalised weights of the last completed layer."""
        return self._w.copy()

    @property
    def particles(self) -> np.ndarray:
        """``(N, D)`` particles of the last completed layer."""
        return self._particles.copy()

    def _check_losses(self, losses: np.ndarray) -> None:
        if self.weighting == "power":
            ok = losses[np.isfinite(losses)]
            if ok.size and (ok.min() < 0.0 or ok.max() > 1.0):
                raise ValueError(
                    f"{type(self).__name__} with weighting='power' weights (1 - f)^β and needs "
                    f"losses in [0, 1]; got [{ok.min():.4g}, {ok.max():.4g}]. Use "
                    "weighting='boltzmann' for other losses."
                )

    def _sample_generation(self) -> np.ndarray:
        k = min(self.generation, len(self.layer_sizes) - 1)
        n = self.layer_sizes[k]
        block = self._blocks[self._stage_block[k]]
        h = self.halfwidth
        idx = self._rng.choice(self._particles.shape[0], size=n, p=self._w)
        x = self._particles[idx].copy()
        if self._stage_first[k]:
            x[:, block] = self._initial_cloud(n, x[:, block], self.spread0, self.init, block)
            return x
        if self.diffusion == "capped_moments":
            std = self._moment_std(x[:, block], self._w[idx], block)
            x[:, block] += self._rng.standard_normal((n, block.size)) * std
            return x
        # N(0, Σ) with Σ = Σ_j w_j d_j d_jᵀ, sampled as Σ_j z_j sqrt(w_j) d_j, z ~ N(0, 1)
        p = self._particles[:, block]
        mean = self._w @ p
        dev = np.sqrt(self._w)[:, None] * (p - mean)
        z = self._rng.standard_normal((n, p.shape[0]))
        noise = np.sqrt(self.noise_scale) * (z @ dev)
        noise += self._rng.standard_normal((n, block.size)) * (self.min_spread * h[block])
        x[:, block] += noise
        return x

    def _energies(self, losses: np.ndarray) -> np.ndarray:
        f = np.asarray(losses, dtype=np.float64)
        if self.weighting == "power":
            with np.errstate(divide="ignore"):
                return np.where(np.isfinite(f), -np.log1p(-np.minimum(f, 1.0)), np.inf)
        return f

    def _update(self, x: np.ndarray, losses: np.ndarray) -> None:
        e = self._energies(losses)
        finite = np.isfinite(e)
        if not finite.any():
            beta = 0.0
            w = np.full(x.shape[0], 1.0 / x.shape[0])
        elif self.beta_rule == "lagged_search":
            first = self._stage_first[min(self.generation, len(self._stage_first) - 1)]
            beta = 1.0 if first else self._next_beta
            w = _weights(np.where(finite, e - e[finite].min(), np.inf), beta)
            self._next_beta = lagged_beta_search(e, beta, self._survival_rate)
        else:
            beta = find_beta(e, self._survival_rate)
            w = _weights(np.where(finite, e - e[finite].min(), np.inf), beta)
        self.betas.append(beta)
        self._particles = x
        self._w = w

    def recommend(self) -> np.ndarray:
        """``(D,)`` the weighted mean of the last completed layer (``x0`` before the first);
        clipped into the box unless ``boundary="none"``."""
        if self.generation == 0:
            return np.array(self.x0)
        return self.mean()

    def mean(self) -> np.ndarray:
        """``(D,)`` the weighted mean of the last completed layer (of the carried particles, or
        ``x0``, before the first); clipped into the box unless ``boundary="none"``."""
        m = self._w @ self._particles
        return m if self.boundary == "none" else np.clip(m, self.lower, self.upper)

    def spread(self) -> float:
        """Mean per-dimension std of the particles (unweighted) in half-widths; before the first
        layer of a cold start, that of the first layer's distribution."""
        if self._particles.shape[0] > 1:
            return population_spread(self._particles, self.halfwidth)
        return nominal_spread(self.init, self.spread0)

    def warm_state(self) -> WarmState:
        """The last completed layer's particles ``(N, D)`` and normalised weights ``(N,)``."""
        return WarmState(
            self.name,
            self.dim,
            {"particles": self._particles.copy(), "weights": self._w.copy()},
            positions=("particles",),
        )
