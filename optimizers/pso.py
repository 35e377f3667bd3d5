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

Boundary handling: velocities are clamped to ``±vmax · (upper − lower)`` per component (always).
Positions (``boundary``): ``"clip"`` (default) clips them onto the box and sets the velocity
component that hit a wall to zero (absorbing walls); ``"reflect"`` mirrors them at the walls and
reverses that velocity component; ``"none"`` leaves them unbounded. Initial positions
(``init``, ``spread0``; as :class:`~optimizers.de.DE`): uniform in the box by default
(``spread0=None``), Gaussian ``x0 + spread0 · h · N(0, I)`` when ``spread0`` is given, or uniform
in ``x0 ± spread0 · h`` (``init="uniform"``); initial velocities are uniform in
``±vmax · (upper − lower)``. Invalid losses never become a personal or global best.

Estimates: :meth:`PSO.recommend` is the best row told (the swarm's best-ever); :meth:`PSO.mean`
the swarm's mean position. :attr:`PSO.population`, :attr:`PSO.velocities` and
:attr:`PSO.personal_bests` expose the swarm; :meth:`PSO.spread` is the positions' mean
per-dimension std in half-widths.

Warm start: :meth:`PSO.warm_state` holds positions, velocities and personal-best positions. The
warm-started swarm's first generation is the carried positions (evaluated afresh) with the carried
velocities; the personal bests' losses belong to the previous problem, so each particle's personal
best restarts at its first evaluated position (the carried personal bests are in the state, and
are recentred with it, for clients that want them). The inertia schedule starts afresh.

Knobs: ``inertia`` (``0.1 .. 2.0``).

Defaults (Table 3): ``popsize=10`` (N), ``phi1 = phi2 = 2.0``, ``w_max=2.0``, ``w_min=0.1``;
``vmax=0.5`` (not given by the paper: half the box width).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import numpy as np

from optimizers.checks import as_int, as_real
from optimizers.generational import GenerationalOptimizer
from optimizers.initial import InitialDistribution, population_spread
from optimizers.warm import Knob, WarmState

__all__ = ["PSO", "inertia_schedule"]


def inertia_schedule(w_max: float, generations: int, steps: int) -> np.ndarray:
    """``(steps,)`` the inertia of eq. 19 at ``c = 0, Δc, 2Δc, ...``, ``Δc = ln(10 w_max) / g``."""
    dc = np.log(10.0 * w_max) / generations
    return w_max / np.exp(dc * np.arange(steps))


class PSO(InitialDistribution, GenerationalOptimizer):
    """PSO with the exponential inertia schedule (see the module docstring).

    Args:
        popsize: N (default 10). phi1, phi2: 2.0. w_max: 2.0. w_min: 0.1.
        vmax: velocity clamp, fraction of the box width (default 0.5).
        spread0: ``None`` (uniform start) or fraction of the half-width around ``x0``.
        init: ``None`` (see ``spread0``), ``"uniform"`` or ``"gaussian"``.
        boundary, warm_start: see :class:`~optimizers.optimizer.Optimizer`.

    Attributes:
        inertia: ω used by the next move (settable).
        inertia_history: ω used by each move so far.
        delta_c: Δc of eq. 19.
    """

    name = "pso"
    supports_warm_start = True
    knobs = MappingProxyType(
        {"inertia": Knob("inertia", 0.1, 2.0, "linear", "inertia ω of the next move")}
    )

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
        **kwargs: Any,
    ) -> None:
        super().__init__(dim, **kwargs)
        self.popsize = as_int("popsize", popsize, low=1)
        self.phi1 = as_real("phi1", phi1, low=0.0)
        self.phi2 = as_real("phi2", phi2, low=0.0)
        w_max = as_real("w_max", w_max, low=0.0, low_open=True)
        w_min = as_real("w_min", w_min, low=0.0, low_open=True)
        if not w_min <= w_max:
            raise ValueError(f"need 0 < w_min <= w_max, got w_min={w_min}, w_max={w_max}")
        vmax = as_real("vmax", vmax, low=0.0, low_open=True)
        self.w_max, self.w_min = w_max, w_min
        self.g_max = max(1, self.budget // self.popsize)
        self.delta_c = float(np.log(10.0 * self.w_max) / self.g_max)
        self.inertia = self.w_max
        self.inertia_history: list[float] = []
        self._vmax = float(vmax) * (self.upper - self.lower)
        self._x: np.ndarray | None = None
        self._v: np.ndarray | None = None
        self._p: np.ndarray | None = None
        self._pf: np.ndarray | None = None
        self._carried: tuple[np.ndarray, np.ndarray] | None = None
        if self.warm_start is not None:
            shape = (self.popsize, self.dim)
            self._carried = (
                self.warm_start.array("positions", shape),
                self.warm_start.array("velocities", shape),
            )
            self.warm_start.array("personal_bests", shape)  # checked, see the module docstring

    @property
    def inertia(self) -> float:
        """ω for the next move (settable, > 0)."""
        return self._inertia

    @inertia.setter
    def inertia(self, value: float) -> None:
        self._inertia = as_real("inertia", value, low=0.0, low_open=True)

    @property
    def population(self) -> np.ndarray | None:
        """``(N, D)`` current positions (``None`` before the first generation is sampled)."""
        return None if self._x is None else self._x.copy()

    @property
    def velocities(self) -> np.ndarray | None:
        """``(N, D)`` current velocities (``None`` before the first generation is sampled)."""
        return None if self._v is None else self._v.copy()

    @property
    def personal_bests(self) -> np.ndarray | None:
        """``(N, D)`` personal-best positions (``None`` before the first generation is told)."""
        return None if self._p is None else self._p.copy()

    def mean(self) -> np.ndarray:
        """``(D,)`` the swarm's mean position (``x0`` before the first generation)."""
        if self._x is not None:
            return self._x.mean(axis=0)
        return np.array(self.x0) if self._carried is None else self._carried[0].mean(axis=0)

    def spread(self) -> float:
        """Mean per-dimension std of the positions in half-widths (before the first generation:
        the initial distribution's)."""
        if self._x is not None:
            return population_spread(self._x, self.halfwidth)
        if self._carried is not None:
            return population_spread(self._carried[0], self.halfwidth)
        return self._initial_spread()

    def warm_state(self) -> WarmState:
        """Positions, velocities and personal bests ``(N, D)`` (see the module docstring)."""
        if self._x is not None:
            x, v = self._x, self._v
        elif self._carried is not None:
            x, v = self._carried
        else:
            x = np.repeat(self.x0[None, :], self.popsize, axis=0)
            v = np.zeros_like(x)
        p = self._p if self._p is not None else x
        return WarmState(
            self.name,
            self.dim,
            {"positions": x.copy(), "velocities": np.array(v), "personal_bests": p.copy()},
            positions=("positions", "personal_bests"),
        )

    def _sample_generation(self) -> np.ndarray:
        n, d = self.popsize, self.dim
        if self._x is None:
            if self._carried is not None:
                x, v0 = self._carried
                self._x = self._bound_positions(x)
                self._v = np.clip(v0, -self._vmax, self._vmax)
                return self._x.copy()
            self._x = self._bound_positions(self._sample_initial(n, self.x0))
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
        if self.boundary == "clip":
            clipped = np.clip(x, self.lower, self.upper)
            v[clipped != x] = 0.0
        elif self.boundary == "reflect":
            clipped = self._bound(x)
            v[clipped != x] *= -1.0
        else:
            clipped = x
        self._x, self._v = clipped, v
        self.inertia_history.append(w)
        self._inertia = max(self.w_min, w * np.exp(-self.delta_c))
        return clipped.copy()

    def _bound_positions(self, x: np.ndarray) -> np.ndarray:
        """Initial positions into the box: clipped as ever under ``"clip"``, else ``_bound``."""
        if self.boundary == "clip":
            return np.clip(x, self.lower, self.upper)
        return self._bound(x)

    def _update(self, x: np.ndarray, losses: np.ndarray) -> None:
        if self._p is None:
            self._p, self._pf = x.copy(), losses.copy()
            return
        assert self._pf is not None
        better = losses < self._pf
        self._p[better] = x[better]
        self._pf[better] = losses[better]
