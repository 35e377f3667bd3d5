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
from scipy.optimize import brentq

from optimizers.checks import as_choice, as_int, as_real, as_spread
from optimizers.generational import GenerationalOptimizer
from optimizers.initial import nominal_spread, population_spread
from optimizers.warm import Knob, WarmState

__all__ = ["APF", "find_beta", "survival_rate_of"]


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

    def gap(t: float) -> float:
        return survival_rate_of(_weights(e, np.exp(t) / scale)) - survival_rate

    lo, hi = -30.0, 40.0
    if gap(lo) <= 0.0:
        return 0.0
    if gap(hi) >= 0.0:
        return float(np.exp(hi) / scale)
    t = brentq(gap, lo, hi, xtol=1e-10, rtol=1e-12, maxiter=200)
    return float(np.exp(t) / scale)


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
        **kwargs: Any,
    ) -> None:
        super().__init__(dim, **kwargs)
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
