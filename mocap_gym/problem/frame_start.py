"""Where a run's frames start: which frames it tracks, each frame's seed, the first start pose.

* Frame ``t`` of a run seeded ``seed`` draws from ``default_rng(SeedSequence(seed,
  spawn_key=(t,)))``, so results do not depend on how frames are scheduled.
* A track whose first frame is 0 starts at the sequence's initial pose; one that starts later
  starts at the true pose of the frame before.
"""

from __future__ import annotations

import numpy as np

from mocap_gym.datasets.sequence import Sequence

__all__ = ["frame_indices", "frame_rng", "start_pose"]


def frame_rng(seed: int, frame: int) -> np.random.Generator:
    """The generator of frame ``frame`` of a run seeded ``seed`` (independent of scheduling)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(frame),)))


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
