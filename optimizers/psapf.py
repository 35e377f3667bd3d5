"""Partitioned-sampling annealed particle filter (PSAPF).

Source: J. Bandouch, F. Engstler and M. Beetz, "Evaluation of hierarchical sampling strategies in
3D human pose estimation", BMVC 2008 (partitioned sampling: J. MacCormick and M. Isard, ECCV
2000); as used in the paper this project reproduces (§4.1.2). PSAPF is
:class:`~optimizers.apf.APF` with partitions: both are built by one construction.

The search space is partitioned into blocks of DOF indices (``partitions``, in order; default the
whole space as one block, which is plain :class:`~optimizers.apf.APF`). Partitions may overlap or
repeat (the authors' code anneals the left arm twice, ``src/algorithms/ann/psapf.cpp``). An APF of ``L`` layers
runs in each partition in turn: a layer diffuses only its partition's DOF, the particle set (all
DOF) is carried on, and weighted resampling links consecutive layers and partitions. The first
layer of a partition diffuses it by ``spread0`` around the carried particles (its DOF have not
been diffused yet, so their covariance is zero); later layers use the covariance-proportional
noise of eq. 6. DOF in no partition stay at ``x0`` (after a warm start: at their carried
values). Warm starts, knobs and the initial distribution are those of APF.

Defaults: ``layers=10``, ``particles = budget // (len(partitions) · layers)`` (remainder spread
over the last layers), other options as :class:`~optimizers.apf.APF`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from optimizers.apf import APF
from optimizers.blocks import as_blocks

__all__ = ["PSAPF", "as_blocks"]  # as_blocks: re-exported from optimizers.blocks, its home


class PSAPF(APF):
    """APF run partition after partition (see the module docstring).

    Args:
        partitions: sequence of ``(k,)`` int arrays of DOF indices, in order; they may overlap
            (default: one block with every DOF).
        layers, particles, survival_rate, noise_scale, min_spread, spread0, init, weighting,
            boundary, warm_start: as :class:`~optimizers.apf.APF`, per partition.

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
        **kwargs: Any,
    ) -> None:
        self._partitions_option = partitions  # read by _partition_blocks, called by APF.__init__
        super().__init__(dim, **kwargs)

    def _partition_blocks(self) -> list[np.ndarray]:
        if self._partitions_option is None:
            return super()._partition_blocks()
        return as_blocks(self._partitions_option, self.dim, what="partitions", overlap=True)

    @property
    def partitions(self) -> list[np.ndarray]:
        """The partitions (blocks of DOF indices), in order."""
        return [b.copy() for b in self._blocks]

    @property
    def partition(self) -> int:
        """Index of the partition the next layer works on."""
        return self._stage_block[min(self.generation, len(self._stage_block) - 1)]
