"""The ask/tell contract of the optimizer zoo, and :class:`Optimizer`, the base class that keeps
its books (the rows asked and not yet told, the budget, the best row so far, the knobs and the
warm-start checks).

Conventions, fixed here once for every optimizer of the zoo:

* **Minimisation.** Lower loss is better.
* **Search space**: a box ``lower <= x <= upper`` of ``D`` dimensions (the mocap environment uses
  the normalised box ``[-1, 1]^D``). The option ``boundary`` (every built-in optimizer takes it)
  says what the box means:

  - ``"clip"`` (default): every row returned by :meth:`Optimizer.ask` lies inside it (rows are
    clipped onto it as a last line of defence; each algorithm documents its own handling);
  - ``"reflect"``: a row outside is mirrored at the walls, repeatedly, until it is inside;
  - ``"none"``: unbounded; the box only gives the scale of the initial distribution, and
    ``ask()`` may return rows outside ``[lower, upper]``.
* **Initial distribution**: population-based optimizers take ``init`` (``"uniform"`` or
  ``"gaussian"``) and ``spread0`` (in box half-widths): the first population is
  ``x0 + spread0 · h · N(0, I)`` or uniform in ``x0 ± spread0 · h`` intersected with the box
  (``h`` = :attr:`Optimizer.halfwidth`); each algorithm documents its default.
* **Estimates**: :meth:`Optimizer.recommend` is the optimizer's own estimate,
  :meth:`Optimizer.mean` the centre of its search distribution, :attr:`Optimizer.result` the best
  row told.
* **Warm starts** (:mod:`optimizers.warm`): :meth:`Optimizer.warm_state` hands the state over to
  the next problem, ``warm_start=state`` builds the next optimizer from it.
* **Knobs**: ``knobs`` (class attribute) declares what a controller may change during a run;
  :meth:`Optimizer.get_knob` / :meth:`Optimizer.set_knob` read and write them (validated), and
  :meth:`Optimizer.spread` measures the search distribution's spread in half-widths.
* **Batches.** ``ask(n)`` returns an ``(n, D) float64`` array, ``tell(x, losses)`` takes rows that
  were asked (bitwise the same values, in any order, all at once or in parts) and their
  ``(n,)`` losses. ``ask()`` without ``n`` returns the optimizer's natural batch (its population,
  or what is left of the current generation).
* **Budget.** ``budget`` is the number of evaluations. ``ask`` never returns more rows than the
  budget has left (asked-but-untold rows count as spent), so the standard loop below spends the
  budget *exactly*; a last generation may be cut short: its rows still count for the best-so-far.
* **Invalid losses.** A loss must be a real number (``None``, complex numbers, strings and other
  objects are a ValueError in :meth:`Optimizer.tell`). NaN, +inf and -inf are all *invalid*:
  they are stored as ``+inf`` (worst possible), never become the best, and get zero weight /
  the worst rank in every algorithm. An algorithm never sees a non-finite value other than
  ``+inf``.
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
``_ask_limit``, ``_check_losses``, ``_stop``, ``recommend``);
:class:`~optimizers.generational.GenerationalOptimizer` implements them once for
population-based algorithms, which then only provide ``_sample_generation`` and ``_update``.
"""

from __future__ import annotations

import abc
import dataclasses
import operator
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from optimizers.checks import RngLike, as_choice, as_generator, as_int, as_real, real_array
from optimizers.space import BOUNDARIES, apply_boundary, as_box
from optimizers.warm import Knob, WarmState

__all__ = ["BudgetExhaustedError", "Optimizer", "Result", "minimize"]


class BudgetExhaustedError(RuntimeError):
    """Raised when more evaluations are asked for than the budget has left: by
    :meth:`Optimizer.ask` once the whole budget has been asked, and by the mocap problem's
    ``FrameProblem.evaluate``."""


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
        boundary: ``"clip"`` (default), ``"reflect"`` or ``"none"`` (see the module docstring).
        warm_start: a :class:`~optimizers.warm.WarmState` of the same algorithm and dimension
            (or its :meth:`~optimizers.warm.WarmState.to_bytes` pickle) to resume from; only for
            classes with ``supports_warm_start``.

    Attributes:
        name: registry name of the algorithm (class attribute).
        knobs: name → :class:`~optimizers.warm.Knob`, what a controller may change (class
            attribute; empty: none).
        supports_warm_start: whether :meth:`warm_state` / ``warm_start=`` work (class attribute).
        dim, lower, upper, budget, x0, boundary: as given (arrays read-only).
        warm_start: the state this optimizer was built from (``None``: a cold start).
    """

    name: ClassVar[str] = ""
    knobs: ClassVar[Mapping[str, Knob]] = {}
    supports_warm_start: ClassVar[bool] = False
    #: ``_ask`` returns rows with ``boundary`` already applied (``ask`` need not apply it again)
    _rows_bounded: ClassVar[bool] = False

    def __init__(
        self,
        dim: int | None = None,
        *,
        lower: Any = None,
        upper: Any = None,
        budget: int,
        rng: RngLike = None,
        x0: Any = None,
        boundary: str = "clip",
        warm_start: WarmState | bytes | None = None,
    ) -> None:
        lo, hi = as_box(dim, lower, upper)
        self.lower = _readonly(lo)
        self.upper = _readonly(hi)
        self.dim = int(lo.size)
        self.budget = as_int("budget", budget, low=1)
        self.boundary = as_choice("boundary", boundary, BOUNDARIES)
        self._rng = as_generator(rng)
        if x0 is None:
            x = 0.5 * (lo + hi)
        else:
            x = real_array("x0", x0)
            if x.shape != (self.dim,):
                raise ValueError(f"x0 must have shape ({self.dim},), got {x.shape}")
            if not np.all(np.isfinite(x)) or np.any(x < lo) or np.any(x > hi):
                raise ValueError("x0 must be finite and inside [lower, upper]")
        self.x0 = _readonly(x)
        self._evaluations = 0
        self._iterations = 0
        self._next_ticket = 0
        # rows asked and not yet told, in the order asked, and their tickets
        self._pending_rows = np.empty((0, self.dim))
        self._pending_tickets = np.empty(0, dtype=np.int64)
        self._xbest = np.array(self.x0)
        self._fbest = float("inf")
        self.warm_start = self._check_warm_start(warm_start)

    def _check_warm_start(self, state: WarmState | bytes | None) -> WarmState | None:
        """The validated warm state (algorithm and dimension); subclasses read its payload."""
        if state is None:
            return None
        if isinstance(state, bytes | bytearray):
            state = WarmState.from_bytes(bytes(state))
        if not isinstance(state, WarmState):
            raise ValueError(
                f"warm_start must be a WarmState (from warm_state()) or None, "
                f"got {type(state).__name__}"
            )
        if not self.supports_warm_start:
            raise ValueError(f"{type(self).__name__} does not support warm starts")
        if state.algorithm != self.name or state.dim != self.dim:
            raise ValueError(
                f"warm_start must be a state of {self.name!r} in dimension {self.dim}; got one of "
                f"{state.algorithm!r} in dimension {state.dim}"
            )
        return state

    def _bound(self, x: np.ndarray) -> np.ndarray:
        """``(n, D)`` rows with the ``boundary`` rule applied (``+ 0.0`` turns -0.0 into 0.0)."""
        return apply_boundary(x, self.lower, self.upper, self.boundary)

    def _initial_cloud(
        self, n: int, centre: np.ndarray, spread: np.ndarray | None, init: str, dims: Any = None
    ) -> np.ndarray:
        """``(n, k)`` draws of an initial distribution over the DOF ``dims`` (default all).

        ``"gaussian"``: ``centre + spread · h · N(0, I)``; ``"uniform"``: uniform in
        ``centre ± spread · h``, intersected with the box unless ``boundary="none"``; with
        ``spread=None`` uniform over the whole box. ``centre`` is ``(k,)`` or ``(n, k)``.
        """
        idx = slice(None) if dims is None else dims
        lo, hi, h = self.lower[idx], self.upper[idx], self.halfwidth[idx]
        k = lo.size
        if init == "gaussian":
            assert spread is not None
            return centre + self._rng.standard_normal((n, k)) * (spread[idx] * h)
        if spread is None:
            return self._rng.uniform(lo, hi, size=(n, k))
        a, b = centre - spread[idx] * h, centre + spread[idx] * h
        if self.boundary != "none":
            a, b = np.maximum(a, lo), np.minimum(b, hi)
        return self._rng.uniform(a, b, size=(n, k))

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
    def _n_pending(self) -> int:
        return len(self._pending_tickets)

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
        if not self._rows_bounded:
            x = self._bound(x)
        tickets = np.arange(self._next_ticket, self._next_ticket + n, dtype=np.int64)
        self._next_ticket += n
        self._pending_rows = np.concatenate([self._pending_rows, x])
        self._pending_tickets = np.concatenate([self._pending_tickets, tickets])
        return x

    def tell(self, x: Any, losses: Any) -> None:
        """Tell the losses of asked rows.

        Args:
            x: ``(n, D)`` rows, each one returned by :meth:`ask` and not yet told (any order).
            losses: ``(n,)`` real numbers; NaN / ±inf are invalid and stored as ``+inf``.

        Raises:
            ValueError: wrong shapes, losses that are not real numbers (``None``, complex,
                strings, objects), or a row that was never asked (or is told twice). Nothing is
                changed when it raises.
        """
        x = real_array("x", x)
        if x.ndim != 2 or x.shape[1] != self.dim or x.shape[0] < 1:
            raise ValueError(f"x must have shape (n, {self.dim}) with n >= 1, got {x.shape}")
        f = _losses(losses)
        if f.shape != (x.shape[0],):
            raise ValueError(f"losses must have shape ({x.shape[0]},), got {f.shape}")
        x = x + 0.0
        told = _match_pending(self._pending_rows, x)
        tickets = self._pending_tickets[told]
        f = np.where(np.isfinite(f), f, np.inf)
        self._check_losses(f)
        keep = np.ones(len(self._pending_tickets), dtype=bool)
        keep[told] = False
        self._pending_rows = self._pending_rows[keep]
        self._pending_tickets = self._pending_tickets[keep]
        self._evaluations += x.shape[0]
        self._iterations += 1
        i = int(f.argmin())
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

    def mean(self) -> np.ndarray:
        """``(D,)`` the centre of the search distribution (here: the best row so far; each
        algorithm documents its own: CMA-ES's mean, a population's mean, ...)."""
        return np.array(self._xbest)

    def spread(self) -> float:
        """The search distribution's spread in box half-widths (each algorithm documents it)."""
        return float("nan")

    def warm_state(self) -> WarmState | None:
        """The state to hand over to the next problem (``None``: no warm start supported)."""
        return None

    # ----------------------------------------------------------------------------- knobs
    def knob_specs(self) -> Mapping[str, Knob]:
        """The knobs of this optimizer (the class's ``knobs``; H-X: those of the running step)."""
        return type(self).knobs

    def _knob(self, name: str) -> Knob:
        specs = self.knob_specs()
        if name not in specs:
            raise ValueError(
                f"{type(self).__name__} has no knob {name!r}; its knobs: "
                f"{', '.join(specs) or 'none'}"
            )
        return specs[name]

    def get_knob(self, name: str) -> float:
        """The current value of the knob ``name`` (ValueError if there is no such knob)."""
        return float(getattr(self, self._knob(name).attr))

    def set_knob(self, name: str, value: float) -> None:
        """Set the knob ``name`` to ``value``: a finite real in the knob's ``[low, high]``."""
        knob = self._knob(name)
        v = as_real(name, value, low=knob.low, high=knob.high)
        setattr(self, knob.attr, v)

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


def _match_pending(pending: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Indices into ``pending`` (P, D) of the told rows ``x`` (n, D), one pending row each.

    A row asked several times is matched to its copies in the order they were asked. The
    common case, ``x`` being the first ``n`` pending rows in order, is one comparison; any
    other order is matched by sorting (no loop over rows). ValueError for a row that was
    never asked, or is told more often than it was asked.
    """
    n = len(x)
    if n <= len(pending) and np.array_equal(x, pending[:n]):
        return np.arange(n)
    both = np.concatenate([pending, x])
    _, key = np.unique(both, axis=0, return_inverse=True)
    key = key.reshape(-1)
    kp, kx = key[: len(pending)], key[len(pending) :]
    by_p = np.argsort(kp, kind="stable")  # equal rows stay in the order asked
    first = np.searchsorted(kp[by_p], kx, side="left")
    count = np.searchsorted(kp[by_p], kx, side="right") - first
    by_x = np.argsort(kx, kind="stable")
    sorted_x = kx[by_x]
    starts = np.searchsorted(sorted_x, sorted_x, side="left")
    occurrence = np.empty(n, dtype=np.int64)
    occurrence[by_x] = np.arange(n) - starts  # k-th copy of its row within x
    bad = np.flatnonzero(occurrence >= count)
    if bad.size:
        raise ValueError(
            f"row {int(bad[0])} of x was never asked (or is told twice); tell exactly the rows "
            "returned by ask(), unmodified"
        )
    return by_p[first + occurrence]


def _losses(losses: Any) -> np.ndarray:
    """``losses`` as a float64 array; ValueError unless every entry is a real number."""
    return real_array("losses", losses)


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
