"""Differential evolution: role differentiation & malleable mating, and plain DE/rand/1/bin.

Sources:

* R. Storn and K. Price, "Differential evolution – a simple and efficient heuristic for global
  optimization over continuous spaces", J. Global Optimization 11, 1997 (DE/rand/1/bin,
  eq. 15–16 of the paper this project reproduces).
* C. García-Martínez, F. J. Rodríguez and M. Lozano, "Role differentiation and malleable mating
  for differential evolution: an analysis on large-scale optimisation", Soft Computing 15, 2011
  (Fig. 5 of the paper this project reproduces).

:class:`DE` follows Fig. 5. Each generation, with the population sorted by loss:
``P`` = best ``N_P``, ``L`` = best ``N_L``, ``C`` = worst ``N_C`` members, and every member is a
*receiving* vector ``x^R`` once:

1. the *placing* vector ``x^P`` is drawn uniformly from ``P \\ {x^R}``;
2. its mating parameters ``(α_L, α_C)`` are altered randomly:
   ``α' = clip(α + N(0, alpha_sigma²), 0, 1)``;
3. the *leading* vector ``x^L`` is chosen from ``L \\ {x^R, x^P}`` and the *correcting* vector
   ``x^C`` from ``C \\ {x^R, x^P, x^L}`` by assortative mating with ``x^P``: candidates are
   ranked by Euclidean distance to ``x^P`` and the one at rank ``round(α' · (k - 1))`` of the
   ``k`` candidates is taken (``α' = 0``: the most similar, positive assortative mating;
   ``α' = 1``: the most dissimilar, negative assortative mating). Where a pool minus the
   excluded vectors is empty, the whole population minus them is used;
4. donor ``V = x^P + F (x^L - x^C)``, binomial crossover with ``x^R`` (eq. 16), then the trial
   ``U`` carries ``α'``, and replaces ``x^R`` (with its parameters) if its loss is not worse.

Fig. 5 leaves the exact form of "alter randomly" and of the assortative mating open; the two
rules above are this implementation's reading. Initial ``α`` are uniform in ``[0, 1]``.

:class:`DERand1Bin` is the classic scheme of eq. 15–16: ``V = x_r1 + F (x_r2 - x_r3)``, with
``r1, r2, r3`` distinct and different from ``i``.

Defaults (Table 3): ``popsize=10`` (N), ``n_placing = n_leading = n_correcting = 5``,
``CR=0.9``, ``F=0.5``. Initial population (``init``, ``spread0`` in half-widths): by default
uniform over the whole box (``spread0=None``) or, if ``spread0`` is given, Gaussian
``x0 + spread0 · h · N(0, I)``; ``init="uniform"`` with a ``spread0`` draws uniformly in
``x0 ± spread0 · h`` intersected with the box, ``init="gaussian"`` needs a ``spread0``. Trial
vectors outside the box are treated by ``boundary`` (default: clipped onto it). Invalid losses
rank worst and never replace a valid member.

Estimates: :meth:`~_DEBase.recommend` is the best member (the best row told);
:meth:`~_DEBase.mean` the population's mean. :meth:`~_DEBase.spread`: the population's mean
per-dimension std in half-widths.

Warm start: :meth:`~_DEBase.warm_state` holds the population ``(N, D)`` and, for :class:`DE`, each
member's ``(α_L, α_C)``. The losses are *not* carried (they belong to the previous problem): the
warm-started optimizer's first generation is the carried population itself, evaluated afresh,
after which the run goes on as usual. ``popsize`` must match the carried population.

Named variants that follow the authors' C++ code (``eyeguas/mmocap``,
``src/algorithms/de/de_d40_mm.h``; see ``docs/protocols.md``):

* ``crossover="exponential"`` (both schemes): from a uniformly drawn coordinate, copy the donor's
  coordinates one after the other (cyclically) while ``U(0, 1) < CR``, at most ``D``: about
  ``CR / (1 - CR)`` coordinates (9 for CR = 0.9), none with probability ``1 - CR``. The default
  ``"binomial"`` is eq. 16.
* ``replacement="better"``: a trial replaces its receiving vector only if strictly better
  (``<``); the default ``"not_worse"`` is ``<=``.
* ``last_generation="discard"``: a generation that spends the rest of the budget is evaluated but
  not merged into the population, and :meth:`~_DEBase.recommend` is the best member of the
  population (the code's estimate: the best of the final population). Default ``"keep"``.
* ``mating="nass"`` (:class:`DE`): the population sorted by loss, the placing vector is drawn
  uniformly from the best ``N_P`` (it may be the receiving vector itself); the leading pool is
  the best ``N_L`` and the correcting pool the worst ``N_C``, each without the placing vector;
  each member carries two integers ``nass`` (leading, correcting), 0 at the start, which the
  placing vector's values give to the trial after a random walk of -1, 0 or +1 (each 1/3) kept
  in ``[-4, 4]``; with ``|nass|`` limited to the pool's size - 1, ``nass > 0`` draws ``nass``
  pool members at random and takes the one closest to the placing vector in L1 distance,
  ``nass < 0`` the farthest of ``-nass``, ``nass = 0`` one at random. The default ``"rank"`` is
  the α rule above.

Knobs: ``F`` (``0.05 .. 1.5``) and ``CR`` (``0 .. 1``).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import numpy as np

from optimizers.checks import as_choice, as_int, as_real
from optimizers.generational import GenerationalOptimizer
from optimizers.initial import InitialDistribution, population_spread
from optimizers.warm import Knob, WarmState

__all__ = ["CROSSOVERS", "DE", "LAST_GENERATIONS", "MATINGS", "REPLACEMENTS", "DERand1Bin"]

CROSSOVERS = ("binomial", "exponential")
REPLACEMENTS = ("not_worse", "better")
LAST_GENERATIONS = ("keep", "discard")
MATINGS = ("rank", "nass")


def _pick_uniform(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """For each row of the ``(N, N)`` bool ``mask``, a uniformly drawn column where it is True."""
    keys = np.where(mask, rng.random(mask.shape), -1.0)
    return np.argmax(keys, axis=1)


def _exponential_mask(rng: np.random.Generator, n: int, d: int, cr: float) -> np.ndarray:
    """``(n, d)`` bool: the coordinates an exponential crossover takes from the donor (see the
    module docstring): a run of ``L`` cyclically consecutive ones from a uniform start, ``L`` the
    number of draws ``U(0, 1) < CR`` before the first that is not, at most ``d``."""
    fails = rng.random((n, d)) >= cr
    length = np.where(fails.any(axis=1), np.argmax(fails, axis=1), d)
    start = rng.integers(d, size=n)
    offset = (np.arange(d)[None, :] - start[:, None]) % d
    return offset < length[:, None]


def _pick_assortative(
    pool: np.ndarray, nass: np.ndarray, dist: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """For each row, a column of the bool ``pool`` by the code's integer assortative mating:
    ``|nass|`` (at least 1) pool members drawn at random, the closest (``nass > 0``) or the
    farthest (``nass < 0``) by ``dist``."""
    keys = np.where(pool, rng.random(pool.shape), np.inf)
    order = np.argsort(np.argsort(keys, axis=1, kind="stable"), axis=1, kind="stable")
    drawn = order < np.maximum(np.abs(nass), 1)[:, None]
    score = np.where(nass[:, None] < 0, -dist, dist)
    return np.argmin(np.where(drawn, score, np.inf), axis=1)


def _pick_ranked(mask: np.ndarray, dist: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """For each row, the allowed column at distance rank ``round(alpha · (k - 1))``."""
    d = np.where(mask, dist, np.inf)
    order = np.argsort(d, axis=1, kind="stable")
    k = mask.sum(axis=1)
    rank = np.rint(alpha * (k - 1)).astype(np.int64)
    return order[np.arange(mask.shape[0]), rank]


class _DEBase(InitialDistribution, GenerationalOptimizer):
    """Population, F / CR, initialisation, crossover and selection shared by both DE schemes."""

    supports_warm_start = True
    knobs = MappingProxyType(
        {
            "F": Knob("F", 0.05, 1.5, "linear", "differential weight F"),
            "CR": Knob("CR", 0.0, 1.0, "linear", "crossover rate CR"),
        }
    )

    def __init__(
        self,
        dim: int | None = None,
        *,
        popsize: int = 10,
        F: float = 0.5,
        CR: float = 0.9,
        crossover: str = "binomial",
        replacement: str = "not_worse",
        last_generation: str = "keep",
        **kwargs: Any,
    ) -> None:
        super().__init__(dim, **kwargs)
        self.crossover = as_choice("crossover", crossover, CROSSOVERS)
        self.replacement = as_choice("replacement", replacement, REPLACEMENTS)
        self.last_generation = as_choice("last_generation", last_generation, LAST_GENERATIONS)
        self.popsize = as_int("popsize", popsize, low=4)
        self.F = F
        self.CR = CR
        self._pop: np.ndarray | None = None
        self._fit: np.ndarray | None = None
        self._carried: np.ndarray | None = None
        if self.warm_start is not None:
            self._carried = self.warm_start.array("population", (self.popsize, self.dim))

    @property
    def F(self) -> float:
        """Differential weight ``F > 0`` (settable)."""
        return self._F

    @F.setter
    def F(self, value: float) -> None:
        self._F = as_real("F", value, low=0.0, low_open=True)

    @property
    def CR(self) -> float:
        """Crossover rate ``CR`` in ``[0, 1]`` (settable)."""
        return self._CR

    @CR.setter
    def CR(self, value: float) -> None:
        self._CR = as_real("CR", value, low=0.0, high=1.0)

    @property
    def population(self) -> np.ndarray | None:
        """``(N, D)`` current population (``None`` before the first generation is told)."""
        return None if self._pop is None else self._pop.copy()

    def recommend(self) -> np.ndarray:
        """``(D,)`` the best row told; with ``last_generation="discard"``, the best member of the
        population (``x0`` before the first generation is told)."""
        if self.last_generation == "keep":
            return super().recommend()
        if self._pop is None or self._fit is None:
            return np.array(self.x0)
        return self._pop[int(np.argmin(self._fit))].copy()

    def mean(self) -> np.ndarray:
        """``(D,)`` the population's mean (before the first generation is told: ``x0``, or the
        carried population's mean)."""
        pop = self._pop if self._pop is not None else self._carried
        return np.array(self.x0) if pop is None else pop.mean(axis=0)

    def spread(self) -> float:
        """The population's mean per-dimension std in half-widths (before the first generation:
        the initial distribution's)."""
        pop = self._pop if self._pop is not None else self._carried
        if pop is None:
            return self._initial_spread()
        return population_spread(pop, self.halfwidth)

    def warm_state(self) -> WarmState:
        """The population (``(N, D)``; before the first generation, the initial one is not yet
        drawn and the state holds ``x0`` repeated, or the carried population)."""
        pop = self._pop if self._pop is not None else self._carried
        if pop is None:
            pop = np.repeat(self.x0[None, :], self.popsize, axis=0)
        return WarmState(
            self.name, self.dim, {"population": pop.copy(), **self._warm_extra()}, ("population",)
        )

    def _warm_extra(self) -> dict[str, Any]:
        return {}

    def _initial(self) -> np.ndarray:
        if self._carried is not None:
            return self._carried.copy()
        return self._sample_initial(self.popsize, self.x0)

    def _crossover(self, target: np.ndarray, donor: np.ndarray) -> np.ndarray:
        n, d = target.shape
        if self.crossover == "exponential":
            return np.where(_exponential_mask(self._rng, n, d, self._CR), donor, target)
        cross = self._rng.random((n, d)) <= self._CR
        cross[np.arange(n), self._rng.integers(d, size=n)] = True
        return np.where(cross, donor, target)

    def _donors(self) -> np.ndarray:
        raise NotImplementedError

    def _sample_generation(self) -> np.ndarray:
        if self._pop is None:
            return self._initial()
        return self._crossover(self._pop, self._donors())

    def _update(self, x: np.ndarray, losses: np.ndarray) -> None:
        if self._pop is None:
            self._pop, self._fit = x.copy(), losses.copy()
            return
        assert self._fit is not None
        if self.last_generation == "discard" and self.evaluations >= self.budget:
            return
        if self.replacement == "better":
            better = (losses < self._fit) & np.isfinite(losses)
            self._pop[better] = x[better]
            self._fit[better] = losses[better]
            self._accepted(better)
            return
        better = (losses <= self._fit) & np.isfinite(losses)
        self._pop[better] = x[better]
        self._fit[better] = losses[better]
        self._accepted(better)

    def _accepted(self, better: np.ndarray) -> None:
        pass


class DERand1Bin(_DEBase):
    """Classic DE/rand/1/bin (eq. 15–16).

    Args:
        popsize: N (default 10, >= 4). F: 0.5. CR: 0.9. spread0, init: see the module docstring.
        boundary, warm_start: see :class:`~optimizers.optimizer.Optimizer`.
    """

    name = "de-rand-1-bin"

    def _donors(self) -> np.ndarray:
        assert self._pop is not None
        n = self.popsize
        keys = self._rng.random((n, n))
        np.fill_diagonal(keys, np.inf)
        r = np.argsort(keys, axis=1)[:, :3]
        p = self._pop
        return p[r[:, 0]] + self._F * (p[r[:, 1]] - p[r[:, 2]])


class DE(_DEBase):
    """DE with role differentiation and malleable mating (Fig. 5; see the module docstring).

    Args:
        popsize: N (default 10). n_placing, n_leading, n_correcting: N_P, N_L, N_C (default 5).
        F: 0.5. CR: 0.9. alpha_sigma: std of the random alteration of α (default 0.1).
        mating: ``"rank"`` (default, α) or ``"nass"`` (the authors' code; module docstring).
        crossover, replacement, last_generation, spread0, init: see the module docstring.
        boundary, warm_start: see :class:`~optimizers.optimizer.Optimizer`.

    Attributes:
        alphas: ``(N, 2)`` each member's ``(α_L, α_C)``.
        nass: ``(N, 2)`` each member's integer ``(nass_L, nass_C)`` (``mating="nass"``).
    """

    name = "de"

    def __init__(
        self,
        dim: int | None = None,
        *,
        n_placing: int = 5,
        n_leading: int = 5,
        n_correcting: int = 5,
        alpha_sigma: float = 0.1,
        mating: str = "rank",
        **kwargs: Any,
    ) -> None:
        super().__init__(dim, **kwargs)
        self.mating = as_choice("mating", mating, MATINGS)
        self.n_placing, self.n_leading, self.n_correcting = (
            as_int(label, v, low=1, high=self.popsize)
            for label, v in (
                ("n_placing", n_placing),
                ("n_leading", n_leading),
                ("n_correcting", n_correcting),
            )
        )
        self.alpha_sigma = as_real("alpha_sigma", alpha_sigma, low=0.0)
        if self.warm_start is None:
            self.alphas = self._rng.uniform(0.0, 1.0, size=(self.popsize, 2))
        else:
            self.alphas = self.warm_start.array("alphas", (self.popsize, 2))
            if np.any(self.alphas < 0) or np.any(self.alphas > 1):
                raise ValueError("corrupt WarmState for 'de': alphas must be in [0, 1]")
        self._trial_alphas: np.ndarray | None = None
        self.nass = np.zeros((self.popsize, 2), dtype=np.int64)
        if self.warm_start is not None and "nass" in self.warm_start.payload:
            self.nass = self.warm_start.array("nass", (self.popsize, 2)).astype(np.int64)
        self._trial_nass: np.ndarray | None = None

    def _warm_extra(self) -> dict[str, Any]:
        if self.mating == "nass":
            return {"alphas": self.alphas.copy(), "nass": self.nass.astype(np.float64)}
        return {"alphas": self.alphas.copy()}

    def _nass_donors(self) -> np.ndarray:
        """The donors of ``mating="nass"`` (see the module docstring)."""
        assert self._pop is not None and self._fit is not None
        n, rng = self.popsize, self._rng
        order = np.argsort(self._fit, kind="stable")
        pop = self._pop[order]  # by loss, best first; row i of the result serves member i
        ranks = np.arange(n)
        placing = rng.integers(self.n_placing, size=n)
        walk = rng.integers(3, size=(n, 2)) - 1
        nass = np.clip(self.nass[order[placing]] + walk, -4, 4)
        not_placing = ranks[None, :] != placing[:, None]
        lead_pool = (ranks < self.n_leading)[None, :] & not_placing
        corr_pool = (ranks >= n - self.n_correcting)[None, :] & not_placing
        dist = np.abs(pop[placing][:, None, :] - pop[None, :, :]).sum(axis=2)
        picks = []
        for k, pool in enumerate((lead_pool, corr_pool)):
            empty = ~pool.any(axis=1)  # a pool of only the placing vector: the rest of them
            pool[empty] = not_placing[empty]
            room = pool.sum(axis=1) - 1
            limited = np.clip(nass[:, k], -room, room)
            picks.append(_pick_assortative(pool, limited, dist, rng))
        self._trial_nass = nass
        return pop[placing] + self._F * (pop[picks[0]] - pop[picks[1]])

    def _donors(self) -> np.ndarray:
        if self.mating == "nass":
            return self._nass_donors()
        assert self._pop is not None and self._fit is not None
        n, pop = self.popsize, self._pop
        ids = np.arange(n)
        order = np.argsort(self._fit, kind="stable")
        in_p = np.zeros(n, bool)
        in_p[order[: self.n_placing]] = True
        in_l = np.zeros(n, bool)
        in_l[order[: self.n_leading]] = True
        in_c = np.zeros(n, bool)
        in_c[order[n - self.n_correcting :]] = True
        free = ids[None, :] != ids[:, None]  # excludes the receiving vector x^R = row i

        def pool(member: np.ndarray, allowed: np.ndarray) -> np.ndarray:
            m = member[None, :] & allowed
            empty = ~m.any(axis=1)
            m[empty] = allowed[empty]
            return m

        p = _pick_uniform(pool(in_p, free), self._rng)
        alpha = np.clip(
            self.alphas[p] + self.alpha_sigma * self._rng.standard_normal((n, 2)), 0.0, 1.0
        )
        dist = np.linalg.norm(pop[p][:, None, :] - pop[None, :, :], axis=2)
        free &= ids[None, :] != p[:, None]
        lead = _pick_ranked(pool(in_l, free), dist, alpha[:, 0])
        free &= ids[None, :] != lead[:, None]
        corr = _pick_ranked(pool(in_c, free), dist, alpha[:, 1])
        self._trial_alphas = alpha
        return pop[p] + self._F * (pop[lead] - pop[corr])

    def _accepted(self, better: np.ndarray) -> None:
        if self.mating == "nass":
            assert self._trial_nass is not None
            self.nass[better] = self._trial_nass[better]
            return
        assert self._trial_alphas is not None
        self.alphas[better] = self._trial_alphas[better]
