"""What a zoo name means for a frame: holistic or hierarchical, and its blocks.

* ``"h-<name>"`` is ``<name>`` run in each step of the paper's 6-step hierarchy (§3.3);
  ``hierarchy=`` gives other steps as data, ``((step name, (joint, ...)), ...)``.
* ``"psapf"`` partitions the search space like the hierarchy (Bandouch et al.), so it is
  hierarchical by itself: its ``partitions`` come from the hierarchy unless given.

The frames a run tracks, their seeds and the start pose: :mod:`mocap_gym.problem.frame_start`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mocap_gym.body.layouts import PAPER_HIERARCHY, DofLayout
from mocap_gym.problem.protocol import family_of

__all__ = [
    "AlgorithmSpec",
    "Hierarchy",
    "parse_algorithm",
]

Hierarchy = tuple[tuple[str, tuple[str, ...]], ...]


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
