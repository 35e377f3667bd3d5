"""What a zoo name means for a frame: holistic or hierarchical, its blocks, its seed, its start.

* ``"h-<name>"`` is ``<name>`` run in each step of the paper's 6-step hierarchy (§3.3);
  ``hierarchy=`` gives other steps as data, ``((step name, (joint, ...)), ...)``.
* ``"psapf"`` partitions the search space like the hierarchy (Bandouch et al.), so it is
  hierarchical by itself: its ``partitions`` come from the hierarchy unless given.
* Frame ``t`` of a run seeded ``seed`` draws from ``default_rng(SeedSequence(seed,
  spawn_key=(t,)))``, so results do not depend on how frames are scheduled.
* A track whose first frame is 0 starts at the sequence's initial pose; one that starts later
  starts at the true pose of the frame before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mocap_gym.body.layouts import PAPER_HIERARCHY, DofLayout
from mocap_gym.datasets.sequence import Sequence
from mocap_gym.problem.protocol import family_of

__all__ = [
    "AlgorithmSpec",
    "Hierarchy",
    "frame_indices",
    "frame_rng",
    "parse_algorithm",
    "start_pose",
]

Hierarchy = tuple[tuple[str, tuple[str, ...]], ...]


def frame_rng(seed: int, frame: int) -> np.random.Generator:
    """The generator of frame ``frame`` of a run seeded ``seed`` (independent of scheduling)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(frame),)))


@dataclass(frozen=True)
class AlgorithmSpec:
    """A zoo name resolved for one layout.

    Attributes:
        label: the name results carry (``"h-cmaes"``, ``"psapf"``, ``"cmaes"``).
        base: the registry name (``"cmaes"``).
        hierarchy: the steps (joint names) of a hierarchical run, else None.
        family: the protocol family (:func:`mocap_gym.problem.protocol.family_of`).
    """

    label: str
    base: str
    hierarchy: Hierarchy | None

    @property
    def hierarchical(self) -> bool:
        """Run block after block by :class:`optimizers.Hierarchical` (H-X)."""
        return self.hierarchy is not None and self.base != "psapf"

    @property
    def family(self) -> str:
        return family_of(self.base)

    def blocks(self, layout: DofLayout) -> list[np.ndarray] | None:
        """The hierarchy's blocks of DOF indices in ``layout`` (H-X only)."""
        return layout.blocks(self.hierarchy) if self.hierarchical else None

    def options(self, layout: DofLayout, options: dict | None) -> dict:
        """``options`` completed for this layout: PSAPF's partitions from the hierarchy."""
        opts = dict(options or {})
        if self.base == "psapf" and "partitions" not in opts:
            opts["partitions"] = [
                b.tolist() for b in layout.blocks(self.hierarchy or PAPER_HIERARCHY)
            ]
        return opts


def parse_algorithm(name: str, hierarchy: Hierarchy | str | None = None) -> AlgorithmSpec:
    """Resolve ``name`` (``"h-<name>"`` allowed) and ``hierarchy`` (None, ``"paper"`` or steps)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"an algorithm is a zoo name such as 'h-cmaes', got {name!r}")
    if hierarchy == "paper":
        hierarchy = PAPER_HIERARCHY
    elif isinstance(hierarchy, str):
        raise ValueError(f"hierarchy must be None, 'paper' or steps as data, got {hierarchy!r}")
    base = name
    if name.startswith("h-"):
        if hierarchy is not None:
            raise ValueError(f"{name!r} is already hierarchical; do not pass hierarchy too")
        base, hierarchy = name[2:], PAPER_HIERARCHY
    if base == "psapf":
        label = "psapf"
        hierarchy = hierarchy or PAPER_HIERARCHY
    else:
        label = f"h-{base}" if hierarchy is not None else base
    return AlgorithmSpec(label=label, base=base, hierarchy=hierarchy)


def start_pose(sequence: Sequence, first_frame: int = 0) -> np.ndarray:
    """The (51,) pose a track whose first frame is ``first_frame`` starts from: the sequence's
    initial pose for frame 0 (or without ground-truth poses), else the previous frame's truth."""
    if first_frame == 0 or sequence.poses is None:
        return np.asarray(sequence.initial_pose, dtype=np.float64).copy()
    return np.asarray(sequence.poses[first_frame - 1], dtype=np.float64).copy()


def frame_indices(n: int, frames: range | slice | None) -> np.ndarray:
    """The frame indices that ``frames`` (None: all, a slice or a range) picks of ``n``."""
    if frames is None:
        return np.arange(n)
    if isinstance(frames, slice):
        return np.arange(n)[frames]
    try:
        idx = np.asarray(list(frames))
    except TypeError:
        raise ValueError(
            f"frames must be None, a slice, a range or frame indices, got {frames!r}"
        ) from None
    if idx.size and (idx.dtype.kind not in "iu" or idx.ndim != 1):
        raise ValueError(f"frames must be integer frame indices, got {frames!r}")
    return idx.astype(int)
