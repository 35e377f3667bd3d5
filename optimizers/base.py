"""The ask/tell protocol of the optimizer zoo and the base classes that do its bookkeeping.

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
  objects are a ValueError in :meth:`Optimizer.tell`). NaN, +inf and -inf are all *invalid*: they are stored as ``+inf`` (worst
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

from optimizers.checks import RngLike, as_generator
from optimizers.generational import GenerationalOptimizer
from optimizers.initial import initial_shape, nominal_spread, population_spread
from optimizers.optimizer import BudgetExhaustedError, Optimizer, Result, minimize
from optimizers.space import BOUNDARIES, reflect

__all__ = [
    "BOUNDARIES",
    "BudgetExhaustedError",
    "GenerationalOptimizer",
    "Optimizer",
    "Result",
    "RngLike",
    "as_generator",
    "initial_shape",
    "minimize",
    "nominal_spread",
    "population_spread",
    "reflect",
]
