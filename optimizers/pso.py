"""Particle swarm optimisation with John et al.'s exponential inertia schedule.

Sources: J. Kennedy and R. Eberhart, "Particle swarm optimization", ICNN 1995; V. John,
E. Trucco and S. Ivekovic, "Markerless human articulated tracking using hierarchical particle
swarm optimisation", Image and Vision Computing 28(11), 2010; Fig. 6 and eq. 17–19 of the paper
this project reproduces.

Each generation, every particle moves (eq. 17–18)::

    v ← ω·v + φ1·r1·(p − x) + φ2·r2·(b − x),   x ← x + v

with ``p`` its own best position, ``b`` the swarm's best, ``r1, r2 ~ U[0, 1]`` per component.
After each move the inertia follows eq. 19, ``ω(c) = ω_max / e^c`` with ``c`` stepping from 0 by
``Δc = ln(10 ω_max) / g_max`` (``g_max = budget // N``), written multiplicatively as
``ω ← max(ω_min, ω · e^{-Δc})`` so that an :attr:`PSO.inertia` set from outside (for example by
a learning agent) is continued by the schedule.

Boundary handling: velocities are clamped to ``±vmax · (upper − lower)`` per component, positions
are clipped onto the box and the velocity component that hit a wall is set to zero (absorbing
walls). Initial positions are uniform in the box (``spread0=None``) or
``x0 + spread0 · h · N(0, I)``; initial velocities are uniform in ``±vmax · (upper − lower)``.
Invalid losses never become a personal or global best.

Defaults (Table 3): ``popsize=10`` (N), ``phi1 = phi2 = 2.0``, ``w_max=2.0``, ``w_min=0.1``;
``vmax=0.5`` (not given by the paper: half the box width).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from optimizers.base import GenerationalOptimizer

__all__ = ["PSO", "inertia_schedule"]


def inertia_schedule(w_max: float, generations: int, steps: int) -> np.ndarray:
    """``(steps,)`` the inertia of eq. 19 at ``c = 0, Δc, 2Δc, ...``, ``Δc = ln(10 w_max) / g``."""
    dc = np.log(10.0 * w_max) / generations
    return w_max / np.exp(dc * np.arange(steps))


class PSO(GenerationalOptimizer):
    """PSO with the exponential inertia schedule (see the module docstring).

    Args:
        popsize: N (default 10). phi1, phi2: 2.0. w_max: 2.0. w_min: 0.1.
        vmax: velocity clamp, fraction of the box width (default 0.5).
        spread0: ``None`` (uniform start) or fraction of the half-width around ``x0``.

    Attributes:
        inertia: ω used by the next move (settable).
        inertia_history: ω used by each move so far.
        delta_c: Δc of eq. 19.
    """

    name = "pso"

    def __init__(
        self,
        dim: int | None = None,
        *,
        popsize: int = 10,
        phi1: float = 2.0,
        phi2: float = 2.0,
        w_max: float = 2.0,
        w_min: float = 0.1,
        vmax: float = 0.5,
        spread0: float | Sequence[float] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(dim, **kwargs)
        if int(popsize) != popsize or popsize < 1:
            raise ValueError(f"popsize must be an int >= 1, got {popsize!r}")
        if not (w_max > 0 and 0 < w_min <= w_max):
            raise ValueError(f"need 0 < w_min <= w_max, got w_min={w_min}, w_max={w_max}")
        if not vmax > 0:
            raise ValueError(f"vmax must be > 0, got {vmax}")
        self.popsize = int(popsize)
        self.phi1, self.phi2 = float(phi1), float(phi2)
        self.w_max, self.w_min = float(w_max), float(w_min)
        self.g_max = max(1, self.budget // self.popsize)
        self.delta_c = float(np.log(10.0 * self.w_max) / self.g_max)
        self.inertia = self.w_max
        self.inertia_history: list[float] = []
        self.spread0 = (
            None
            if spread0 is None
            else np.broadcast_to(np.asarray(spread0, dtype=np.float64), (self.dim,)).copy()
        )
        self._vmax = float(vmax) * (self.upper - self.lower)
        self._x: np.ndarray | None = None
        self._v: np.ndarray | None = None
        self._p: np.ndarray | None = None
        self._pf: np.ndarray | None = None

    @property
    def inertia(self) -> float:
        """ω for the next move (settable, > 0)."""
        return self._inertia

    @inertia.setter
    def inertia(self, value: float) -> None:
        if not float(value) > 0:
            raise ValueError(f"inertia must be > 0, got {value}")
        self._inertia = float(value)

    def _sample_generation(self) -> np.ndarray:
        n, d = self.popsize, self.dim
        if self._x is None:
            if self.spread0 is None:
                x = self._rng.uniform(self.lower, self.upper, size=(n, d))
            else:
                x = self.x0 + self._rng.standard_normal((n, d)) * (self.spread0 * self.halfwidth)
            self._x = np.clip(x, self.lower, self.upper)
            self._v = self._rng.uniform(-self._vmax, self._vmax, size=(n, d))
            return self._x.copy()
        assert self._v is not None and self._p is not None and self._pf is not None
        b = self._p[np.argmin(self._pf)]
        r1 = self._rng.random((n, d))
        r2 = self._rng.random((n, d))
        w = self._inertia
        v = w * self._v + self.phi1 * r1 * (self._p - self._x) + self.phi2 * r2 * (b - self._x)
        v = np.clip(v, -self._vmax, self._vmax)
        x = self._x + v
        clipped = np.clip(x, self.lower, self.upper)
        v[clipped != x] = 0.0
        self._x, self._v = clipped, v
        self.inertia_history.append(w)
        self._inertia = max(self.w_min, w * np.exp(-self.delta_c))
        return clipped.copy()

    def _update(self, x: np.ndarray, losses: np.ndarray) -> None:
        if self._p is None:
            self._p, self._pf = x.copy(), losses.copy()
            return
        assert self._pf is not None
        better = losses < self._pf
        self._p[better] = x[better]
        self._pf[better] = losses[better]
