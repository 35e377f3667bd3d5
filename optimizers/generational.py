"""The base of the population-based algorithms: ask/tell served from whole generations."""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from optimizers.optimizer import Optimizer

__all__ = ["GenerationalOptimizer"]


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

    _rows_bounded = True  # each generation is bounded once, when sampled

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
            self._gen = self._bound(g)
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
