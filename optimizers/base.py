"""The ask/tell protocol of the optimizer zoo and the base classes that do its bookkeeping.

Conventions, fixed here once for every optimizer of the zoo:

* **Minimisation.** Lower loss is better.
* **Search space**: a box ``lower <= x <= upper`` of ``D`` dimensions (the mocap environment uses
  the normalised box ``[-1, 1]^D``). Every row returned by :meth:`Optimizer.ask` lies inside it
  (rows are clipped into the box as a last line of defence; each algorithm documents its own
  boundary handling).
* **Batches.** ``ask(n)`` returns an ``(n, D) float64`` array, ``tell(x, losses)`` takes rows that
  were asked (bitwise the same values, in any order, all at once or in parts) and their
  ``(n,)`` losses. ``ask()`` without ``n`` returns the optimizer's natural batch (its population,
  or what is left of the current generation).
* **Budget.** ``budget`` is the number of evaluations. ``ask`` never returns more rows than the
  budget has left (asked-but-untold rows count as spent), so the standard loop below spends the
  budget *exactly*; a last generation may be cut short: its rows still count for the best-so-far.
* **Invalid losses.** NaN, +inf and -inf are all *invalid*: they are stored as ``+inf`` (worst
  possible), never become the best, and get zero weight / the worst rank in every algorithm. An
  algorithm never sees a non-finite value other than ``+inf``.
* **Randomness** comes only from the explicit :class:`numpy.random.Generator` given as ``rng``
  (an ``int`` seed or ``None`` are turned into one by :func:`numpy.random.default_rng`); the
  global NumPy state is never read nor written. Same seed, same calls → same result.
* **Pickling.** Every optimizer pickles at any point of a run and continues identically.

The loop (also available as :func:`minimize`)::

    opt = optimizers.make("cmaes", dim=10, budget=500, rng=0)
    while not opt.stop():
        x = opt.ask()              # (n, D) float64, inside the box
        opt.tell(x, fun(x))        # fun: (n, D) -> (n,)
    opt.result.xbest, opt.result.fbest, opt.recommend()

Subclasses implement the template hooks ``_ask`` / ``_tell`` (and optionally ``_default_n``,
``_ask_limit``, ``_check_losses``, ``_stop``, ``recommend``); :class:`GenerationalOptimizer`
implements them once for population-based algorithms, which then only provide
``_sample_generation`` and ``_update``.
"""

from __future__ import annotations

import abc
import dataclasses
import operator
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

__all__ = [
    "BudgetExhaustedError",
    "GenerationalOptimizer",
    "Optimizer",
    "Result",
    "as_generator",
    "minimize",
]

RngLike = np.random.Generator | int | None


class BudgetExhaustedError(RuntimeError):
    """Raised by :meth:`Optimizer.ask` when the whole budget has already been asked."""


def as_generator(rng: RngLike) -> np.random.Generator:
    """Return ``rng`` if it is a Generator, else ``numpy.random.default_rng(rng)`` (int or None)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, int | np.integer) and not isinstance(rng, bool)):
        return np.random.default_rng(rng)
    raise ValueError(
        f"rng must be a numpy.random.Generator, an int seed or None; got {type(rng).__name__}"
    )


@dataclasses.dataclass(frozen=True)
class Result:
    """Immutable summary of a run so far.

    Attributes:
        xbest: ``(D,) float64`` best row told so far (read-only); the start point ``x0`` while no
            valid loss has been told.
        fbest: its loss; ``inf`` while no valid loss has been told.
        evaluations: number of rows told.
        iterations: number of :meth:`Optimizer.tell` calls.
        stop_reasons: what :meth:`Optimizer.stop` says (empty while the run goes on).
    """

    xbest: np.ndarray
    fbest: float
    evaluations: int
    iterations: int
    stop_reasons: dict[str, Any]


def _as_box(dim: int | None, lower: Any, upper: Any) -> tuple[np.ndarray, np.ndarray]:
    """Resolve ``dim`` / ``lower`` / ``upper`` into two ``(D,)`` float64 arrays."""
    if lower is None and upper is None:
        if dim is None:
            raise ValueError("give the search space: dim=D (box [-1, 1]^D) or lower= and upper=")
        d = operator.index(dim)
        if d < 1:
            raise ValueError(f"dim must be >= 1, got {dim}")
        return -np.ones(d), np.ones(d)
    if lower is None or upper is None:
        raise ValueError("give both lower= and upper= (or only dim= for the box [-1, 1]^D)")
    lo = np.array(lower, dtype=np.float64)
    hi = np.array(upper, dtype=np.float64)
    if dim is not None:
        lo = np.broadcast_to(lo, (operator.index(dim),)).copy()
        hi = np.broadcast_to(hi, (operator.index(dim),)).copy()
    if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
        raise ValueError(
            f"lower and upper must be 1-D arrays of the same length D >= 1; "
            f"got shapes {lo.shape} and {hi.shape}"
        )
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("lower and upper must be finite")
    if np.any(hi <= lo):
        bad = np.flatnonzero(hi <= lo)
        raise ValueError(
            f"upper must be > lower in every dimension; not so at indices {bad.tolist()}"
        )
    return lo, hi


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


class Optimizer(abc.ABC):
    """Base class: the public ask/tell/stop/result/recommend API and its bookkeeping.

    Args:
        dim: number of dimensions ``D``; alone, it means the box ``[-1, 1]^D``.
        lower, upper: ``(D,)`` bounds of the box (instead of, or broadcast to, ``dim``).
        budget: number of evaluations, ``>= 1``.
        rng: a :class:`numpy.random.Generator`, an int seed or ``None``.
        x0: ``(D,)`` start point inside the box; default its centre.

    Attributes:
        name: registry name of the algorithm (class attribute).
        dim, lower, upper, budget, x0: as given (arrays read-only).
    """

    name: ClassVar[str] = ""

    def __init__(
        self,
        dim: int | None = None,
        *,
        lower: Any = None,
        upper: Any = None,
        budget: int,
        rng: RngLike = None,
        x0: Any = None,
    ) -> None:
        lo, hi = _as_box(dim, lower, upper)
        self.lower = _readonly(lo)
        self.upper = _readonly(hi)
        self.dim = int(lo.size)
        if isinstance(budget, bool):
            raise ValueError(f"budget must be an int >= 1, got {budget!r}")
        try:
            budget = operator.index(budget)
        except TypeError:
            raise ValueError(f"budget must be an int >= 1, got {budget!r}") from None
        if budget < 1:
            raise ValueError(f"budget must be an int >= 1, got {budget}")
        self.budget = int(budget)
        self._rng = as_generator(rng)
        if x0 is None:
            x = 0.5 * (lo + hi)
        else:
            x = np.array(x0, dtype=np.float64)
            if x.shape != (self.dim,):
                raise ValueError(f"x0 must have shape ({self.dim},), got {x.shape}")
            if not np.all(np.isfinite(x)) or np.any(x < lo) or np.any(x > hi):
                raise ValueError("x0 must be finite and inside [lower, upper]")
        self.x0 = _readonly(x)
        self._evaluations = 0
        self._iterations = 0
        self._next_ticket = 0
        self._pending: dict[bytes, list[int]] = {}
        self._n_pending = 0
        self._xbest = np.array(self.x0)
        self._fbest = float("inf")

    # ----------------------------------------------------------------------------- properties
    @property
    def halfwidth(self) -> np.ndarray:
        """``(D,)`` half the box width: the unit of every spread option (``sigma0``, ...)."""
        return 0.5 * (self.upper - self.lower)

    @property
    def evaluations(self) -> int:
        """Rows told so far."""
        return self._evaluations

    @property
    def pending(self) -> int:
        """Rows asked and not yet told."""
        return self._n_pending

    @property
    def remaining(self) -> int:
        """Budget that can still be asked: ``budget - evaluations - pending``."""
        return self.budget - self._evaluations - self._n_pending

    @property
    def askable(self) -> int:
        """The largest ``n`` that :meth:`ask` accepts right now (0: tell pending rows first)."""
        limit = self._ask_limit()
        return self.remaining if limit is None else min(self.remaining, limit)

    @property
    def batch_size(self) -> int:
        """The natural batch: what ``ask()`` returns at the start of a generation."""
        return self._default_n()

    @property
    def result(self) -> Result:
        """Best-so-far summary (a frozen :class:`Result`)."""
        return Result(
            xbest=_readonly(self._xbest),
            fbest=float(self._fbest),
            evaluations=self._evaluations,
            iterations=self._iterations,
            stop_reasons=self.stop(),
        )

    # ----------------------------------------------------------------------------- public API
    def ask(self, n: int | None = None) -> np.ndarray:
        """Ask for candidates.

        Args:
            n: number of rows; ``None`` for the natural batch (see :attr:`batch_size`).

        Returns:
            ``(m, D) float64`` rows inside the box with ``m = min(n, remaining)``.

        Raises:
            BudgetExhaustedError: nothing of the budget is left to ask.
            ValueError: ``n`` is not a positive int, or exceeds :attr:`askable` (for example a
                population-based optimizer whose current generation must be told first).
        """
        if self.remaining <= 0:
            raise BudgetExhaustedError(
                f"the budget of {self.budget} evaluations is spent "
                f"({self._evaluations} told, {self._n_pending} pending); check stop() before ask()"
            )
        if n is None:
            n = self._default_n()
        else:
            if isinstance(n, bool):
                raise ValueError(f"n must be a positive int or None, got {n!r}")
            try:
                n = operator.index(n)
            except TypeError:
                raise ValueError(f"n must be a positive int or None, got {n!r}") from None
            if n < 1:
                raise ValueError(f"n must be a positive int or None, got {n}")
        n = min(n, self.remaining)
        limit = self.askable
        if limit == 0:
            raise ValueError(
                f"{type(self).__name__} cannot ask before the {self._n_pending} pending rows "
                "are told (its current generation is complete)"
            )
        if n > limit:
            raise ValueError(
                f"{type(self).__name__} can give at most {limit} rows now (askable), asked for "
                f"{n}; tell the pending rows or ask for fewer"
            )
        x = np.asarray(self._ask(n), dtype=np.float64)
        if x.shape != (n, self.dim):
            raise RuntimeError(
                f"{type(self).__name__}._ask returned {x.shape}, not {(n, self.dim)}"
            )
        x = np.clip(x, self.lower, self.upper) + 0.0  # "+ 0.0" turns -0.0 into 0.0
        for row in x:
            self._pending.setdefault(row.tobytes(), []).append(self._next_ticket)
            self._next_ticket += 1
        self._n_pending += n
        return x

    def tell(self, x: Any, losses: Any) -> None:
        """Tell the losses of asked rows.

        Args:
            x: ``(n, D)`` rows, each one returned by :meth:`ask` and not yet told (any order).
            losses: ``(n,)`` losses; NaN / ±inf are invalid and stored as ``+inf``.

        Raises:
            ValueError: wrong shapes, or a row that was never asked (or is told twice). Nothing is
                changed when it raises.
        """
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.dim or x.shape[0] < 1:
            raise ValueError(f"x must have shape (n, {self.dim}) with n >= 1, got {x.shape}")
        try:
            f = np.asarray(losses, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"losses must be a 1-D array of numbers: {err}") from None
        if f.shape != (x.shape[0],):
            raise ValueError(f"losses must have shape ({x.shape[0]},), got {f.shape}")
        x = x + 0.0
        used: dict[bytes, int] = {}
        tickets = np.empty(x.shape[0], dtype=np.int64)
        for i, row in enumerate(x):
            key = row.tobytes()
            k = used.get(key, 0)
            queue = self._pending.get(key, ())
            if k >= len(queue):
                raise ValueError(
                    f"row {i} of x was never asked (or is told twice); tell exactly the rows "
                    "returned by ask(), unmodified"
                )
            tickets[i] = queue[k]
            used[key] = k + 1
        f = np.where(np.isfinite(f), f, np.inf)
        self._check_losses(f)
        for key, k in used.items():
            del self._pending[key][:k]
            if not self._pending[key]:
                del self._pending[key]
        self._n_pending -= x.shape[0]
        self._evaluations += x.shape[0]
        self._iterations += 1
        i = int(np.argmin(f))
        if f[i] < self._fbest:
            self._fbest = float(f[i])
            self._xbest = x[i].copy()
        self._tell(x, f, tickets)

    def stop(self) -> dict[str, Any]:
        """Reasons to stop, empty while the run should go on: ``{"budget": budget}`` once spent."""
        reasons = dict(self._stop())
        if self._evaluations >= self.budget:
            reasons["budget"] = self.budget
        return reasons

    def recommend(self) -> np.ndarray:
        """``(D,)`` the optimizer's estimate: the best row so far unless documented otherwise."""
        return np.array(self._xbest)

    # ----------------------------------------------------------------------------- hooks
    @abc.abstractmethod
    def _ask(self, n: int) -> np.ndarray:
        """Return ``(n, D)`` candidates; ``1 <= n <= askable`` is checked by :meth:`ask`."""

    @abc.abstractmethod
    def _tell(self, x: np.ndarray, losses: np.ndarray, tickets: np.ndarray) -> None:
        """Receive ``(n, D)`` asked rows, ``(n,)`` losses (finite or ``+inf``), ``(n,)`` tickets.

        A ticket is the position of the row in the sequence of all rows ever asked (0, 1, ...).
        """

    def _default_n(self) -> int:
        """Size of the natural batch (``ask()`` without ``n``)."""
        return 1

    def _ask_limit(self) -> int | None:
        """Most rows askable now apart from the budget (``None``: no limit)."""
        return None

    def _check_losses(self, losses: np.ndarray) -> None:
        """Raise ValueError if the algorithm cannot take these losses (called before any change)."""

    def _stop(self) -> Mapping[str, Any]:
        """Algorithm-specific stop reasons (the base adds ``budget``)."""
        return {}

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(dim={self.dim}, budget={self.budget}, "
            f"evaluations={self._evaluations}, fbest={self._fbest:.6g})"
        )


class GenerationalOptimizer(Optimizer):
    """Base of the population-based algorithms: ask/tell served from whole generations.

    A subclass samples a generation with :meth:`_sample_generation` and learns from it in
    :meth:`_update` once *all* its rows are told. ``ask(n)`` hands out the next ``n`` rows of the
    current generation; a new generation is sampled only when the current one is fully told, so
    ``ask(n)`` may not span two generations (``askable`` says how many rows are available).
    When the budget ends inside a generation, its told rows count for the best-so-far but the
    generation never reaches :meth:`_update`.

    Attributes:
        generation: number of generations completed (told and learnt from).
    """

    def __init__(self, dim: int | None = None, **kwargs: Any) -> None:
        super().__init__(dim, **kwargs)
        self.generation = 0
        self._gen: np.ndarray | None = None
        self._gen_losses: np.ndarray | None = None
        self._gen_handed = 0
        self._gen_told = 0
        self._gen_first_ticket = 0

    @abc.abstractmethod
    def _sample_generation(self) -> np.ndarray:
        """Return the next generation, ``(lambda, D)``."""

    @abc.abstractmethod
    def _update(self, x: np.ndarray, losses: np.ndarray) -> None:
        """Learn from a whole generation: ``(lambda, D)`` rows in sampling order and losses."""

    def _ensure_generation(self) -> None:
        if self._gen is None:
            g = np.asarray(self._sample_generation(), dtype=np.float64)
            if g.ndim != 2 or g.shape[1] != self.dim or g.shape[0] < 1:
                raise RuntimeError(f"{type(self).__name__} sampled a generation of shape {g.shape}")
            self._gen = np.clip(g, self.lower, self.upper) + 0.0
            self._gen_losses = np.full(g.shape[0], np.nan)
            self._gen_handed = 0
            self._gen_told = 0
            self._gen_first_ticket = self._next_ticket

    def _ask_limit(self) -> int:
        self._ensure_generation()
        assert self._gen is not None
        return self._gen.shape[0] - self._gen_handed

    def _default_n(self) -> int:
        return max(1, self._ask_limit())

    def _ask(self, n: int) -> np.ndarray:
        self._ensure_generation()
        assert self._gen is not None
        rows = self._gen[self._gen_handed : self._gen_handed + n]
        self._gen_handed += n
        return rows.copy()

    def _tell(self, x: np.ndarray, losses: np.ndarray, tickets: np.ndarray) -> None:
        assert self._gen is not None and self._gen_losses is not None
        pos = tickets - self._gen_first_ticket
        self._gen_losses[pos] = losses
        self._gen_told += len(pos)
        if self._gen_told == self._gen.shape[0]:
            gen, f = self._gen, self._gen_losses
            self._gen = None
            self._gen_losses = None
            self._update(gen, f)
            self.generation += 1


def minimize(
    fun: Callable[[np.ndarray], Any], optimizer: Optimizer, *, batch: int | None = None
) -> Result:
    """Run ``optimizer`` on ``fun`` until it stops; return its :class:`Result`.

    Args:
        fun: batched objective, ``(n, D) float64 -> (n,)`` losses.
        optimizer: a fresh (or partly run) optimizer.
        batch: rows per ask; ``None`` for the optimizer's natural batch.
    """
    while not optimizer.stop():
        x = optimizer.ask(batch)
        losses = np.asarray(fun(x), dtype=np.float64)
        if losses.shape != (x.shape[0],):
            raise ValueError(
                f"fun must map (n, D) to (n,) losses; got {losses.shape} for n={x.shape[0]}"
            )
        optimizer.tell(x, losses)
    return optimizer.result
