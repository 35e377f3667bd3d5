"""The one interface every tracked sequence offers, whatever its source.

A :class:`Sequence` is what the environment and the tracker consume: a calibrated camera rig,
per-frame foreground masks (lazily loaded, memory bounded), and the ground truth. Sources: the
on-disk format (:mod:`mocap_gym.datasets.formats.disk`), synthetic recordings
(:mod:`mocap_gym.datasets.synthetic.recording`), the HumanEva-I loader
(:mod:`mocap_gym.datasets.formats.humaneva`).

Ground truth: ``markers`` (T, 15, 3) mm, the HumanEva virtual joints of
:data:`mocap_gym.body.skeleton.MARKERS` (NaN where unknown), ``valid`` (T,) bool frames that
count in the error (eq. 20), and, for synthetic data, the true ``poses`` (T, 51). ``initial_pose``
(51,) is the start for frame 0 (``docs/format.md``, ground_truth.npz).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import OrderedDict
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from mocap_gym.rendering.foreground import Foreground


def lru_get(
    cache: OrderedDict, key: Any, load: Callable[[Any], np.ndarray], size: int
) -> np.ndarray:
    """``cache[key]``, loaded by ``load(key)`` (made read-only) on a miss; at most ``size`` kept."""
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = load(key)
    value.setflags(write=False)
    cache[key] = value
    while len(cache) > size:
        cache.popitem(last=False)
    return value


class Sequence(ABC):
    """Abstract multi-view sequence. Subclasses implement :meth:`_load_masks`."""

    name: str
    rig: Any  # mocap_gym.cameras.CameraRig
    fps: float
    markers: np.ndarray  # (T, 15, 3) float64 mm
    valid: np.ndarray  # (T,) bool
    poses: np.ndarray | None  # (T, 51) ground-truth full poses, or None (real data)
    initial_pose: np.ndarray  # (51,)
    subject: str  # name of the recorded subject (a key of mocap_gym.body.mesh.SUBJECTS or other)
    metadata: dict

    def __len__(self) -> int:
        return int(self.markers.shape[0])

    @property
    def n_cameras(self) -> int:
        return len(self.rig.cameras)

    def _check_frame(self, t: int) -> int:
        t = int(t)
        if not 0 <= t < len(self):
            raise IndexError(f"frame {t} out of range for sequence {self.name!r} of {len(self)}")
        return t

    @abstractmethod
    def _load_masks(self, t: int) -> np.ndarray:
        """(V, H, W) bool foreground masks of frame t."""

    def masks(self, t: int) -> np.ndarray:
        return self._load_masks(self._check_frame(t))

    def foreground(self, t: int) -> Foreground:
        """Frame t's :class:`Foreground` (masks + cached counts), cached for the last few frames."""
        t = self._check_frame(t)
        cache: dict[int, Foreground] = self.__dict__.setdefault("_fg_cache", {})
        if t not in cache:
            if len(cache) >= 4:
                cache.pop(next(iter(cache)))
            cache[t] = Foreground(self._load_masks(t))
        return cache[t]

    def frames(self) -> Iterator[int]:
        """Indices of the frames to track: all frames (evaluation skips invalid ones)."""
        return iter(range(len(self)))

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_fg_cache", None)
        return state


class ArraySequence(Sequence):
    """An in-memory sequence (masks (T, V, H, W) bool): for tests and small synthetic suites."""

    def __init__(
        self,
        name: str,
        rig: Any,
        masks: np.ndarray,
        markers: np.ndarray,
        *,
        fps: float,
        poses: np.ndarray | None = None,
        valid: np.ndarray | None = None,
        initial_pose: np.ndarray | None = None,
        subject: str = "unknown",
        metadata: dict | None = None,
    ) -> None:
        masks = np.asarray(masks)
        t = masks.shape[0]
        if masks.ndim != 4 or masks.shape[1] != len(rig.cameras):
            raise ValueError(f"masks must be (T, V={len(rig.cameras)}, H, W), got {masks.shape}")
        markers = np.asarray(markers, dtype=np.float64)
        if markers.shape[0] != t or markers.shape[1:] != (15, 3):
            raise ValueError(f"markers must be ({t}, 15, 3) mm, got {markers.shape}")
        if poses is not None:
            poses = np.asarray(poses, dtype=np.float64)
            if poses.shape != (t, 51):
                raise ValueError(f"poses must be ({t}, 51), got {poses.shape}")
        if initial_pose is None:
            if poses is None:
                raise ValueError("initial_pose is required when poses are not given")
            initial_pose = poses[0]
        self.name = name
        self.rig = rig
        self._masks = masks != 0
        self.markers = markers
        self.poses = poses
        self.valid = (
            np.all(np.isfinite(markers), axis=(1, 2)) if valid is None else np.asarray(valid, bool)
        )
        self.initial_pose = np.asarray(initial_pose, dtype=np.float64)
        self.fps = float(fps)
        self.subject = subject
        self.metadata = dict(metadata or {})

    def _load_masks(self, t: int) -> np.ndarray:
        return self._masks[t]
