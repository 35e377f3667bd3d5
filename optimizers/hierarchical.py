"""Hierarchical wrapper: H-X from any optimizer X (§3.3 of the paper this project reproduces).

The DOF are split into blocks (disjoint index arrays, in order). Step ``k`` runs a fresh inner
optimizer X on block ``k`` only, over the sub-box of that block, starting at the current point;
every other DOF stays at the current point. DOF in no block stay at ``x0``.

**Keeping a step** (``keep``): when a step has spent its budget, its estimate (``step_estimate``)
becomes the new current point of its block

* ``"if_not_worse"`` (default): only if the step's loss does not worsen the reference,
  ``fbest <= reference``;
* ``"if_better"``: only if it improves it strictly, ``fbest < reference``;
* ``"always"``: every step's result is kept.

The reference starts at ``f0`` (the loss of ``x0`` when the caller gives it; the tracker does: the
start pose's fitness) or ``+inf`` without it (then the first step is kept whenever it found a
valid loss), and becomes the loss of each kept step. A step without any valid loss is never kept
by the first two rules.

**The step's estimate** (``step_estimate``): ``"best"`` (default) the step's best told row;
``"mean"`` the inner optimizer's :meth:`~optimizers.optimizer.Optimizer.mean` (CMA-ES's mean, APF's
weighted mean, ...). The mean is not evaluated (that would cost budget): in the keep rule its
loss is read as the step's ``fbest``, the best loss the step's distribution reached.
``"recommend"`` the inner optimizer's own :meth:`~optimizers.optimizer.Optimizer.recommend` (DE with
``last_generation="discard"``: the best of its final population, as the authors' H-DE installs,
``src/algorithms/de/dehumanparttracker.cpp``); its loss, too, is read as the step's ``fbest``.

**Budget split** (``split``): ``None`` or ``"even"`` gives every step ``budget // steps``, the
remainder one evaluation each to the last steps; ``"dof"`` weights the steps by their block sizes;
a sequence gives relative weights per step (largest-remainder rounding: the budget is always spent
exactly). ``"adaptive"`` starts even and ends a step early when its inner optimizer stops by its
own :meth:`~optimizers.optimizer.Optimizer.stop` (a reason other than the budget) or *stagnates*: its
best loss has not decreased over ``patience`` consecutive generations (default 5; a generation
is a completed generation of a population-based inner optimizer, else one tell). The unspent
budget goes to the later steps in proportion to their planned budgets (the last step never ends
early). The split of the steps not yet started can also be changed during the run
(:meth:`Hierarchical.set_split`, :meth:`Hierarchical.set_share`), and a step can be ended early
(:meth:`Hierarchical.end_step`) — the knobs an agent may drive.

**Bounds**: the wrapper does not bound rows itself; each step's inner optimizer does, with its own
``boundary`` option (given through ``make(..., boundary=...)`` like any inner option).

**Estimates**: :meth:`Hierarchical.recommend` is the current point (the kept step results);
:meth:`Hierarchical.mean` the current point with the running step's mean inserted.

**Warm start**: :meth:`Hierarchical.warm_state` holds one inner state per step (the step's final
state; the running step's current one; ``None`` for steps that never ran or whose inner
optimizer has no warm start), with the blocks and the inner name. A wrapper built from it gives
step ``k``'s inner optimizer the state of step ``k``; the blocks and the inner name must match.

**Knobs**: :meth:`Hierarchical.active` is the running step's inner optimizer (starting the step
if needed); ``knob_specs``, ``get_knob``, ``set_knob`` and ``spread`` forward to it.

From the registry: ``optimizers.make("cmaes", dim=D, budget=B, hierarchy=blocks, split=None,
keep=..., step_estimate=..., **cmaes_options)`` — any registry name, ``ng:`` ones included.

Each step's inner optimizer gets a child Generator spawned from the wrapper's ``rng``.
``ask(n)`` cannot span two steps; :attr:`askable` says how many rows the current step can give.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from optimizers.blocks import apportion, as_blocks
from optimizers.checks import as_choice, as_int, as_real
from optimizers.optimizer import Optimizer
from optimizers.warm import Knob, WarmState

__all__ = ["KEEP_RULES", "SPLITS", "STEP_ESTIMATES", "Hierarchical", "apportion"]

InnerFactory = Callable[..., Optimizer]
KEEP_RULES = ("if_not_worse", "if_better", "always")
STEP_ESTIMATES = ("best", "mean", "recommend")
SPLITS = ("even", "dof", "adaptive")

#: set by :mod:`optimizers.registry` (which imports this module, never the other way round):
#: ``(name, options) -> factory`` for a registry-name ``inner``.
_name_factory: Callable[[str, dict[str, Any]], InnerFactory] | None = None


def set_name_factory(resolver: Callable[[str, dict[str, Any]], InnerFactory]) -> None:
    """Install how a registry name becomes an inner factory (done by :mod:`optimizers.registry`)."""
    global _name_factory
    _name_factory = resolver


class Hierarchical(Optimizer):
    """Run an inner optimizer block after block (see the module docstring).

    Args:
        inner: a registry name, or a callable ``(lower=, upper=, budget=, rng=, x0=) ->
            Optimizer`` (it must pickle for the wrapper to pickle; with warm starts it is also
            called with ``warm_start=``).
        blocks: sequence of int index arrays, disjoint, in order.
        split: ``None`` / ``"even"``, ``"dof"``, ``"adaptive"``, or relative budget weights per
            block.
        inner_options: options for a registry-name ``inner``.
        f0: the loss of ``x0`` when the caller knows it (e.g. the start pose's fitness, computed
            outside the budget): the keep rule's first reference.
        keep: ``"if_not_worse"`` (default), ``"if_better"`` or ``"always"``.
        step_estimate: ``"best"`` (default), ``"mean"`` or ``"recommend"``.
        patience: generations without improvement that end a step under ``split="adaptive"``.
        warm_start: a state of :meth:`warm_state` (same blocks, same inner name).

    Attributes:
        blocks: the blocks. step: index of the current (or next) step. inner: the current
        step's optimizer (``None`` between steps). step_budgets: budget of every step.
        step_results: ``(step, fbest, kept)`` of each finished step.
    """

    name = "hierarchical"
    supports_warm_start = True

    def __init__(
        self,
        inner: str | InnerFactory,
        blocks: Sequence[Sequence[int]],
        dim: int | None = None,
        *,
        split: Sequence[float] | str | None = None,
        inner_options: dict[str, Any] | None = None,
        f0: float | None = None,
        keep: str = "if_not_worse",
        step_estimate: str = "best",
        patience: int = 5,
        **kwargs: Any,
    ) -> None:
        boundary = kwargs.pop("boundary", None)
        super().__init__(dim, boundary="none", **kwargs)
        self.blocks = as_blocks(blocks, self.dim)
        if inner_options is not None and not isinstance(inner_options, dict):
            raise ValueError(f"inner_options must be a dict, got {type(inner_options).__name__}")
        options = dict(inner_options or {})
        if boundary is not None:
            options["boundary"] = boundary
        if isinstance(inner, str):
            if _name_factory is None:  # pragma: no cover - optimizers/__init__ imports the registry
                raise ValueError("registry names need optimizers.registry imported")
            self._factory: InnerFactory = _name_factory(inner, options)
            self.inner_name = inner
        elif callable(inner):
            if options:
                raise ValueError("inner_options (and boundary=) only go with a registry name")
            self._factory = inner
            self.inner_name = ""
        else:
            raise ValueError(f"inner must be a registry name or a callable, got {inner!r}")
        self.boundary = options.get("boundary", "clip") if isinstance(inner, str) else "clip"
        self.keep = as_choice("keep", keep, KEEP_RULES)
        self.step_estimate = as_choice("step_estimate", step_estimate, STEP_ESTIMATES)
        self.patience = as_int("patience", patience, low=1)
        steps = len(self.blocks)
        self.split = "weights"
        if split is None or (isinstance(split, str) and split in ("even", "adaptive")):
            self.split = "even" if split is None else split
            self._plan = [self.budget // steps] * steps
            for k in range(self.budget - sum(self._plan)):
                self._plan[steps - 1 - k] += 1
        elif isinstance(split, str):
            self.split = as_choice("split", split, SPLITS)
            self._plan = apportion(self.budget, [b.size for b in self.blocks])
        else:
            if not isinstance(split, Sequence) or len(split) != steps:
                raise ValueError(
                    f"split must be 'even', 'dof', 'adaptive' or {steps} weights (one per "
                    f"block), got {split!r}"
                )
            self._plan = apportion(self.budget, split)
        self.step = 0
        self.inner: Optimizer | None = None
        self.step_results: list[tuple[int, float, bool]] = []
        self._current = np.array(self.x0)
        self._current_f = float("inf") if f0 is None else as_real("f0 (the loss of x0)", f0)
        self._step_states: list[WarmState | None] = [None] * steps
        if self.warm_start is not None:
            self._step_states = self._read_warm(self.warm_start)
        self._stall = 0
        self._seen_generations = 0
        self._step_best = float("inf")

    def _read_warm(self, state: WarmState) -> list[WarmState | None]:
        blocks = state.payload.get("blocks")
        steps = state.payload.get("steps")
        if not isinstance(blocks, tuple) or not isinstance(steps, tuple):
            raise ValueError("corrupt WarmState for 'hierarchical': needs 'blocks' and 'steps'")
        same = len(blocks) == len(self.blocks) and all(
            np.array_equal(np.asarray(a), b) for a, b in zip(blocks, self.blocks, strict=False)
        )
        if not same:
            raise ValueError(
                "warm_start was written for another partition layout: expected blocks "
                f"{[b.tolist() for b in self.blocks]}, got {[np.asarray(a).tolist() for a in blocks]}"
            )
        inner = state.payload.get("inner", "")
        if self.inner_name and inner != self.inner_name:
            raise ValueError(
                f"warm_start holds inner states of {inner!r}, expected {self.inner_name!r}"
            )
        if len(steps) != len(self.blocks):
            raise ValueError("corrupt WarmState for 'hierarchical': one state per step needed")
        for k, (s, b) in enumerate(zip(steps, self.blocks, strict=True)):
            if s is not None and (not isinstance(s, WarmState) or s.dim != b.size):
                raise ValueError(
                    f"corrupt WarmState for 'hierarchical': step {k} needs a state of dimension "
                    f"{b.size} or None, got {s!r}"
                )
        return list(steps)

    # ---------------------------------------------------------------------- control knobs
    @property
    def n_steps(self) -> int:
        return len(self.blocks)

    @property
    def step_budgets(self) -> tuple[int, ...]:
        """Budget of every step (finished steps: what they spent)."""
        return tuple(self._plan)

    @property
    def current(self) -> np.ndarray:
        """``(D,)`` the current point (other DOF are fixed at it)."""
        return self._current.copy()

    def _first_open(self) -> int:
        """Index of the first step whose budget is not yet committed."""
        return self.step + (1 if self.inner is not None else 0)

    def _uncommitted(self) -> int:
        return int(sum(self._plan[self._first_open() :]))

    def set_split(self, weights: Sequence[float]) -> None:
        """Re-split the budget of the steps not yet started, proportionally to ``weights``."""
        k = self._first_open()
        if isinstance(weights, str) or not isinstance(weights, Sequence | np.ndarray):
            raise ValueError(f"set_split needs a sequence of weights, got {weights!r}")
        if len(weights) != self.n_steps - k:
            raise ValueError(
                f"set_split needs {self.n_steps - k} weights (steps not yet started), "
                f"got {len(weights)}"
            )
        if k < self.n_steps:
            self._plan[k:] = apportion(self._uncommitted(), weights)

    def set_share(self, fraction: float) -> None:
        """Give the next step not yet started ``fraction`` of the uncommitted budget; the rest is
        split evenly over the steps after it (the last step always gets all that is left)."""
        k = self._first_open()
        if k >= self.n_steps:
            raise ValueError("every step has started; nothing left to share")
        fraction = as_real("fraction", fraction, low=0.0, high=1.0)
        later = self.n_steps - k - 1
        if later == 0:
            return
        self.set_split([fraction] + [(1.0 - fraction) / later] * later)

    def end_step(self) -> None:
        """End the current step now; its unspent budget goes to the later steps (by their split)."""
        if self.inner is None:
            raise ValueError("no step is running")
        if self.inner.pending:
            raise ValueError(f"tell the {self.inner.pending} pending rows before end_step()")
        if self.step == self.n_steps - 1:
            raise ValueError("the last step cannot end early: its budget would be lost")
        unspent = self._plan[self.step] - self.inner.evaluations
        self._plan[self.step] = self.inner.evaluations
        later = self._plan[self.step + 1 :]
        weights = later if sum(later) > 0 else [1.0] * len(later)
        extra = apportion(unspent, weights) if unspent else [0] * len(later)
        self._plan[self.step + 1 :] = [a + b for a, b in zip(later, extra, strict=True)]
        self._finish_step()

    def active(self) -> Optimizer | None:
        """The running step's inner optimizer, starting the next step if none runs (``None``
        once every step has finished)."""
        return self._prepare()

    def knob_specs(self) -> Mapping[str, Knob]:
        """The knobs of the running step's inner optimizer (none once every step finished)."""
        inner = self.active()
        return {} if inner is None else inner.knob_specs()

    def get_knob(self, name: str) -> float:
        """The running step's inner optimizer's knob ``name``."""
        inner = self.active()
        if inner is None:
            raise ValueError(f"every step has finished: no knob {name!r} to read")
        return inner.get_knob(name)

    def set_knob(self, name: str, value: float) -> None:
        """Set the running step's inner optimizer's knob ``name`` (starting the step if needed)."""
        inner = self.active()
        if inner is None:
            raise ValueError(f"every step has finished: no knob {name!r} to set")
        inner.set_knob(name, value)

    def spread(self) -> float:
        """The running step's inner optimizer's spread (NaN once every step has finished)."""
        inner = self.active()
        return float("nan") if inner is None else inner.spread()

    def warm_state(self) -> WarmState:
        """One inner state per step (see the module docstring)."""
        states = list(self._step_states)
        if self.inner is not None:
            states[self.step] = self.inner.warm_state()
        return WarmState(
            self.name,
            self.dim,
            {
                "inner": self.inner_name,
                "blocks": tuple(b.copy() for b in self.blocks),
                "steps": tuple(states),
            },
        )

    # ---------------------------------------------------------------------- mechanics
    def _bound(self, x: np.ndarray) -> np.ndarray:
        """Rows as the inner optimizer bounded them (``+ 0.0`` turns -0.0 into 0.0)."""
        return np.asarray(x, dtype=np.float64) + 0.0

    def _finish_step(self) -> None:
        assert self.inner is not None
        r = self.inner.result
        f = float(r.fbest)
        if self.keep == "if_not_worse":
            keep = bool(np.isfinite(f) and f <= self._current_f)
        elif self.keep == "if_better":
            keep = bool(np.isfinite(f) and f < self._current_f)
        else:
            keep = True
        if keep:
            if self.step_estimate == "recommend":
                est = self.inner.recommend()
            else:
                est = r.xbest if self.step_estimate == "best" else self.inner.mean()
            self._current[self.blocks[self.step]] = est
            self._current_f = f
        self.step_results.append((self.step, f, keep))
        state = self.inner.warm_state() if self.inner.supports_warm_start else None
        if state is not None:
            self._step_states[self.step] = state
        self.inner = None
        self.step += 1

    def _prepare(self) -> Optimizer | None:
        """Finish a spent step, start the next one with budget; return the running one."""
        if self.inner is not None and self.inner.remaining == 0 and self.inner.pending == 0:
            self._finish_step()
        while self.inner is None and self.step < self.n_steps:
            if self._plan[self.step] == 0:
                self.step_results.append((self.step, float("inf"), False))
                self.step += 1
                continue
            b = self.blocks[self.step]
            warm = self._step_states[self.step]
            self.inner = self._factory(
                lower=self.lower[b],
                upper=self.upper[b],
                budget=self._plan[self.step],
                rng=self._rng.spawn(1)[0],
                x0=self._current[b],
                **({} if warm is None else {"warm_start": warm}),
            )
            self._stall = 0
            self._seen_generations = 0
            self._step_best = float("inf")
        return self.inner

    def _ask_limit(self) -> int:
        inner = self._prepare()
        return 0 if inner is None else inner.askable

    def _default_n(self) -> int:
        inner = self._prepare()
        return 1 if inner is None else max(1, min(inner.batch_size, inner.remaining))

    def _ask(self, n: int) -> np.ndarray:
        inner = self._prepare()
        assert inner is not None
        xin = inner.ask(n)
        x = np.repeat(self._current[None, :], xin.shape[0], axis=0)
        x[:, self.blocks[self.step]] = xin
        return x

    def _check_losses(self, losses: np.ndarray) -> None:
        if self.inner is not None:
            self.inner._check_losses(losses)

    def _tell(self, x: np.ndarray, losses: np.ndarray, tickets: np.ndarray) -> None:
        assert self.inner is not None
        self.inner.tell(x[:, self.blocks[self.step]], losses)
        if self.inner.remaining == 0 and self.inner.pending == 0:
            self._finish_step()
        elif self.split == "adaptive":
            self._adapt()

    def _adapt(self) -> None:
        """``split="adaptive"``: end a stagnating or stopped step (see the module docstring)."""
        inner = self.inner
        assert inner is not None
        if inner.pending or self.step == self.n_steps - 1:
            return
        gens = getattr(inner, "generation", None)
        gens = inner.result.iterations if not isinstance(gens, int) else gens
        if gens == self._seen_generations:
            return
        self._seen_generations = gens
        f = inner.result.fbest
        if f < self._step_best:
            self._step_best, self._stall = f, 0
        else:
            self._stall += 1
        stopped = bool(set(inner.stop()) - {"budget"})
        if stopped or self._stall >= self.patience:
            self.end_step()

    def recommend(self) -> np.ndarray:
        """``(D,)`` the current point: the best kept step result."""
        return self._current.copy()

    def mean(self) -> np.ndarray:
        """``(D,)`` the current point with the running step's inner mean in its block."""
        x = self._current.copy()
        if self.inner is not None:
            x[self.blocks[self.step]] = self.inner.mean()
        return x
