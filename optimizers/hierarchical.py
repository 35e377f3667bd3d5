"""Hierarchical wrapper: H-X from any optimizer X (SPEC §4, §3.3 of the paper reproduced).

The DOF are split into blocks (disjoint index arrays, in order). Step ``k`` runs a fresh inner
optimizer X on block ``k`` only, over the sub-box of that block, starting at the current point;
every other DOF stays at the current point. When a step has spent its budget, its best row is
kept as the new current point only if its loss does not worsen the best loss so far: that of
``x0`` when the caller gives it as ``f0`` (the tracker does: the start pose's fitness), else the
first step is kept whenever it found a valid loss. DOF in no block stay at ``x0``.

Budget split: ``split=None`` gives every step ``budget // steps``, the remainder one evaluation
each to the last steps; ``split`` may give relative weights per step instead (largest-remainder
rounding, the budget is always spent exactly). The split of the steps not yet started can be
changed during the run (:meth:`Hierarchical.set_split`, :meth:`Hierarchical.set_share`), and a
step can be ended early (:meth:`Hierarchical.end_step`), its unspent budget going to the later
steps — the knobs an agent may drive.

From the registry: ``optimizers.make("cmaes", dim=D, budget=B, hierarchy=blocks, split=None,
**cmaes_options)`` — any registry name, ``ng:`` ones included.

Each step's inner optimizer gets a child Generator spawned from the wrapper's ``rng``.
``ask(n)`` cannot span two steps; :attr:`askable` says how many rows the current step can give.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from optimizers.base import Optimizer
from optimizers.psapf import as_blocks

__all__ = ["Hierarchical", "apportion"]

InnerFactory = Callable[..., Optimizer]


def apportion(total: int, weights: Sequence[float]) -> list[int]:
    """Split the int ``total`` into ``len(weights)`` ints proportional to ``weights``.

    Largest-remainder rounding; ties go to the later parts. ``weights`` must be >= 0 with a
    positive sum.
    """
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size == 0 or np.any(~np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError(f"weights must be >= 0 with a positive sum, got {list(weights)}")
    exact = total * w / w.sum()
    out = np.floor(exact).astype(np.int64)
    rest = int(total - out.sum())
    frac = exact - out
    order = np.lexsort((-np.arange(w.size), -frac))  # largest fraction, then later index
    out[order[:rest]] += 1
    return out.tolist()


class _RegistryFactory:
    """Picklable ``make(name, **options)`` for the inner optimizers."""

    def __init__(self, name: str, options: dict[str, Any]) -> None:
        self.name = name
        self.options = dict(options)

    def __call__(self, **kwargs: Any) -> Optimizer:
        from optimizers.registry import make

        return make(self.name, **kwargs, **self.options)


class Hierarchical(Optimizer):
    """Run an inner optimizer block after block (see the module docstring).

    Args:
        inner: a registry name, or a callable ``(lower=, upper=, budget=, rng=, x0=) ->
            Optimizer`` (it must pickle for the wrapper to pickle).
        blocks: sequence of int index arrays, disjoint, in order.
        split: relative budget weights per block (default even).
        inner_options: options for a registry-name ``inner``.
        f0: the loss of ``x0`` when the caller knows it (e.g. the start pose's fitness, computed
            outside the budget): then the first step, too, is kept only if it does not worsen
            it. Without it the first step's result is always kept.

    Attributes:
        blocks: the blocks. step: index of the current (or next) step. inner: the current
        step's optimizer (``None`` between steps). step_budgets: budget of every step.
        step_results: ``(step, fbest, kept)`` of each finished step.
    """

    name = "hierarchical"

    def __init__(
        self,
        inner: str | InnerFactory,
        blocks: Sequence[Sequence[int]],
        dim: int | None = None,
        *,
        split: Sequence[float] | None = None,
        inner_options: dict[str, Any] | None = None,
        f0: float | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(dim, **kwargs)
        self.blocks = as_blocks(blocks, self.dim)
        if isinstance(inner, str):
            self._factory: InnerFactory = _RegistryFactory(inner, inner_options or {})
        elif callable(inner):
            if inner_options:
                raise ValueError("inner_options only go with a registry name as inner")
            self._factory = inner
        else:
            raise ValueError(f"inner must be a registry name or a callable, got {inner!r}")
        steps = len(self.blocks)
        if split is None:
            self._plan = [self.budget // steps] * steps
            for k in range(self.budget - sum(self._plan)):
                self._plan[steps - 1 - k] += 1
        else:
            if len(split) != steps:
                raise ValueError(f"split needs {steps} weights (one per block), got {len(split)}")
            self._plan = apportion(self.budget, split)
        self.step = 0
        self.inner: Optimizer | None = None
        self.step_results: list[tuple[int, float, bool]] = []
        self._current = np.array(self.x0)
        if f0 is not None and not np.isfinite(f0):
            raise ValueError(f"f0 must be a finite loss of x0, got {f0}")
        self._current_f = float("inf") if f0 is None else float(f0)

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
        if not 0.0 <= float(fraction) <= 1.0:
            raise ValueError(f"fraction must be in [0, 1], got {fraction}")
        later = self.n_steps - k - 1
        if later == 0:
            return
        self.set_split([float(fraction)] + [(1.0 - float(fraction)) / later] * later)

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

    # ---------------------------------------------------------------------- mechanics
    def _finish_step(self) -> None:
        assert self.inner is not None
        r = self.inner.result
        keep = bool(np.isfinite(r.fbest) and r.fbest <= self._current_f)
        if keep:
            self._current[self.blocks[self.step]] = r.xbest
            self._current_f = float(r.fbest)
        self.step_results.append((self.step, float(r.fbest), keep))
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
            self.inner = self._factory(
                lower=self.lower[b],
                upper=self.upper[b],
                budget=self._plan[self.step],
                rng=self._rng.spawn(1)[0],
                x0=self._current[b],
            )
        return self.inner

    def _ask_limit(self) -> int:
        inner = self._prepare()
        return 0 if inner is None else inner.askable

    def _default_n(self) -> int:
        inner = self._prepare()
        return 1 if inner is None else max(1, min(inner._default_n(), inner.remaining))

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

    def recommend(self) -> np.ndarray:
        """``(D,)`` the current point: the best kept step result."""
        return self._current.copy()
