"""The source skeleton clip: what a BVH or ASF/AMC file holds, before retargeting.

A :class:`SourceClip` is a kinematic tree in the *file's* units and axes (CMU: Y up, the subject
faces +Z at rest, left is +X), with per-frame local rotation matrices and root translations. Both
readers (:mod:`.bvh`, :mod:`.asf_amc`) produce one, and :mod:`.retarget` consumes it, so the
retargeter knows nothing about file formats.

Conventions (BVH semantics, which ASF/AMC is converted to):

* joint ``j`` sits at ``pos[parent] + R_global[parent] @ offsets[j]``;
* ``R_global[j] = R_global[parent] @ local[j]``; the root's position is ``root_positions``;
* zero rotation everywhere is the skeleton's *rest pose* (for CMU files a T-pose).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: CMU axes (X left, Y up, Z forward) → ours (X left, Z up, -Y forward): ours = M @ cmu.
CMU_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
CMU_TO_WORLD.setflags(write=False)


def axis_rotation(axis: str, angles: np.ndarray) -> np.ndarray:
    """Rotations about the ``"x"``, ``"y"`` or ``"z"`` axis: angles (...,) rad → (..., 3, 3)."""
    a = np.asarray(angles, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros((*a.shape, 3, 3))
    i = "xyz".index(axis.lower())
    j, k = (i + 1) % 3, (i + 2) % 3
    out[..., i, i] = 1.0
    out[..., j, j] = c
    out[..., k, k] = c
    out[..., k, j] = s
    out[..., j, k] = -s
    return out


@dataclass(frozen=True)
class SourceClip:
    """A skeleton animation in its file's units and axes.

    Attributes:
        names: (J,) joint names (CMU BVH names where the reader knows them).
        parents: (J,) int, parent index or -1 for the root (parents come first).
        offsets: (J, 3) float64, file units: rest position relative to the parent joint.
        end_sites: (J, 3) float64, file units: end-site offset of a leaf joint, NaN elsewhere.
        local_rotations: (T, J, 3, 3) float64: each joint's rotation relative to its rest pose,
            in its parent's (rest-aligned) frame.
        root_positions: (T, 3) float64, file units: the root joint's position.
        fps: frames per second.
        unit_mm: millimetres per file unit (only informative: retargeting rescales anyway).
        to_world: (3, 3) rotation from the file's axes to ours (Z up, facing -Y).
        source: where the clip came from (a path), for messages.
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    end_sites: np.ndarray
    local_rotations: np.ndarray = field(repr=False)
    root_positions: np.ndarray = field(repr=False)
    fps: float
    unit_mm: float = 1.0
    to_world: np.ndarray = field(default_factory=lambda: CMU_TO_WORLD.copy(), repr=False)
    source: str = ""

    def __post_init__(self) -> None:
        j = len(self.names)
        t = self.n_frames
        if self.parents.shape != (j,) or self.offsets.shape != (j, 3):
            raise ValueError(f"{self.source}: parents/offsets do not match the {j} joints")
        if self.local_rotations.shape != (t, j, 3, 3) or self.root_positions.shape != (t, 3):
            raise ValueError(
                f"{self.source}: local_rotations must be (T, {j}, 3, 3) and root_positions "
                f"(T, 3), got {self.local_rotations.shape} and {self.root_positions.shape}"
            )
        if any(p >= i for i, p in enumerate(self.parents)):
            raise ValueError(f"{self.source}: joints must be ordered parents first")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"{self.source}: fps must be positive, got {self.fps}")

    @property
    def n_frames(self) -> int:
        return int(self.local_rotations.shape[0])

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(
                f"{self.source}: no joint named {name!r}; joints are {list(self.names)}"
            ) from None

    def forward(self, frames: slice | np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics in file units and axes.

        Returns global rotations (T, J, 3, 3) and joint positions (T, J, 3).
        """
        sel = slice(None) if frames is None else frames
        local = self.local_rotations[sel]
        root = self.root_positions[sel]
        rot = np.empty_like(local)
        pos = np.empty((*local.shape[:2], 3))
        for j, p in enumerate(self.parents):
            if p < 0:
                rot[:, j] = local[:, j]
                pos[:, j] = root
            else:
                rot[:, j] = rot[:, p] @ local[:, j]
                pos[:, j] = pos[:, p] + rot[:, p] @ self.offsets[j]
        return rot, pos

    def rest_positions(self) -> np.ndarray:
        """(J, 3) file units: joint positions of the rest pose (root at the origin)."""
        pos = np.zeros((len(self.names), 3))
        for j, p in enumerate(self.parents):
            if p >= 0:
                pos[j] = pos[p] + self.offsets[j]
        return pos

    def subset(self, frames: slice | np.ndarray) -> SourceClip:
        """The same clip restricted to ``frames``."""
        return SourceClip(
            names=self.names,
            parents=self.parents,
            offsets=self.offsets,
            end_sites=self.end_sites,
            local_rotations=self.local_rotations[frames],
            root_positions=self.root_positions[frames],
            fps=self.fps,
            unit_mm=self.unit_mm,
            to_world=self.to_world,
            source=self.source,
        )
