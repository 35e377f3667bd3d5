"""Plug in your own optimizer (a (1+λ) evolution strategy, under 30 lines) and compare it with APF.

python examples/custom_optimizer.py --budget 500 --seeds 3
"""

from __future__ import annotations

import argparse

import numpy as np

import optimizers
from mocap_gym.datasets.suites import get_sequence
from mocap_gym.tracking.tracker import track


# ---- the whole optimizer: subclass GenerationalOptimizer, sample a generation, learn from it.
class OnePlusLambda(optimizers.GenerationalOptimizer):
    """(1+λ)-ES with the 1/5th success rule, in the box; ``sigma`` in half-widths."""

    name = "one-plus-lambda"

    def __init__(self, dim=None, *, popsize: int = 10, sigma: float = 0.3, **kwargs):
        super().__init__(dim, **kwargs)
        self.popsize, self.sigma = int(popsize), float(sigma)
        self._parent, self._fparent = np.array(self.x0), np.inf

    def _sample_generation(self) -> np.ndarray:
        step = self._rng.normal(size=(self.popsize, self.dim)) * self.sigma * self.halfwidth
        return self._parent + step

    def _update(self, x: np.ndarray, losses: np.ndarray) -> None:
        i = int(np.argmin(losses))
        success = losses[i] < self._fparent
        if success:
            self._parent, self._fparent = x[i], losses[i]
        self.sigma *= 1.5 if success else 1.5**-0.25


optimizers.register("one-plus-lambda", OnePlusLambda)
# ---- that's all: it now runs in the tracker, the envs and the bench, holistic or hierarchical.


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequence", default="builtin-small/S1_walking")
    parser.add_argument("--budget", type=int, default=500)
    parser.add_argument("--frames", type=int, default=None)
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args(argv)
    sequence = get_sequence(args.sequence)
    frames = None if args.frames is None else range(min(args.frames, len(sequence)))
    for name in ("apf", "one-plus-lambda", "h-one-plus-lambda"):
        errors = [
            track(sequence, name, budget=args.budget, seed=s, frames=frames).mean_error_mm
            for s in range(args.seeds)
        ]
        print(f"{name:>18}: mean error {np.mean(errors):6.1f} mm  (seeds: {np.round(errors, 1)})")


if __name__ == "__main__":
    main()
