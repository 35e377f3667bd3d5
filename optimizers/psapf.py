"""Partitioned-sampling annealed particle filter (PSAPF).

Source: J. Bandouch, F. Engstler and M. Beetz, "Evaluation of hierarchical sampling strategies in
3D human pose estimation", BMVC 2008 (partitioned sampling: J. MacCormick and M. Isard, ECCV
2000); as used in the paper this project reproduces (§4.1.2).

The search space is partitioned into blocks of DOF indices (``partitions``, in order; default the
whole space as one block, which is plain :class:`~optimizers.apf.APF`). An APF of ``L`` layers
runs in each partition in turn: a layer diffuses only its partition's DOF, the particle set (all
DOF) is carried on, and weighted resampling links consecutive layers and partitions. The first
layer of a partition diffuses it by ``spread0`` around the carried particles (its DOF have not
been diffused yet, so their covariance is zero); later layers use the covariance-proportional
noise of eq. 6. DOF in no partition stay at ``x0``.

Defaults: ``layers=10``, ``particles = budget // (len(partitions) · layers)`` (remainder spread
over the last layers), other options as :class:`~optimizers.apf.APF`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from optimizers.apf import APF

__all__ = ["PSAPF", "as_blocks"]


def as_blocks(blocks: Any, dim: int, *, what: str = "blocks") -> list[np.ndarray]:
    """Validate a sequence of DOF index blocks: non-empty int arrays in ``[0, dim)``, disjoint."""
    if isinstance(blocks, np.ndarray) and blocks.ndim == 1:
        blocks = [blocks]
    try:
        out = [np.asarray(b) for b in blocks]
    except TypeError:
        raise ValueError(f"{what} must be a sequence of index arrays, got {blocks!r}") from None
    if not out:
        raise ValueError(f"{what} must hold at least one block of DOF indices")
    seen: set[int] = set()
    for k, b in enumerate(out):
        if b.ndim != 1 or b.size == 0 or not np.issubdtype(b.dtype, np.integer):
            raise ValueError(f"{what}[{k}] must be a non-empty 1-D array of ints, got {b!r}")
        if b.min() < 0 or b.max() >= dim:
            raise ValueError(f"{what}[{k}] has indices outside [0, {dim}): {b.tolist()}")
        dup = seen.intersection(b.tolist())
        if dup or len(set(b.tolist())) != b.size:
            raise ValueError(f"{what} must be disjoint; index {sorted(dup or b.tolist())} repeats")
        seen.update(b.tolist())
        out[k] = b.astype(np.int64)
    return out


class PSAPF(APF):
    """APF run partition after partition (see the module docstring).

    Args:
        partitions: sequence of ``(k,)`` int arrays of DOF indices, disjoint, in order
            (default: one block with every DOF).
        layers, particles, survival_rate, noise_scale, min_spread, spread0, weighting: as
            :class:`~optimizers.apf.APF`, per partition.

    Attributes:
        partitions: the validated blocks.
        partition: index of the partition of the next layer.
    """

    name = "psapf"

    def __init__(
        self,
        dim: int | None = None,
        *,
        partitions: Sequence[Sequence[int]] | None = None,
        layers: int = 10,
        particles: int | None = None,
        survival_rate: float = 0.5,
        noise_scale: float = 0.5,
        min_spread: float = 1e-3,
        spread0: float | Sequence[float] = 0.5,
        weighting: str = "power",
        **kwargs: Any,
    ) -> None:
        super(APF, self).__init__(dim, **kwargs)
        if partitions is None:
            self._blocks = [np.arange(self.dim)]
        else:
            self._blocks = as_blocks(partitions, self.dim, what="partitions")
        self._init_schedule(layers, particles, spread0, noise_scale, min_spread, weighting)
        self.survival_rate = survival_rate

    @property
    def partitions(self) -> list[np.ndarray]:
        """The partitions (blocks of DOF indices), in order."""
        return [b.copy() for b in self._blocks]

    @property
    def partition(self) -> int:
        """Index of the partition the next layer works on."""
        return self._stage_block[min(self.generation, len(self._stage_block) - 1)]
