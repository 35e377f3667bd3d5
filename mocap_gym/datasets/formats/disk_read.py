"""Reading sequence folders: :func:`load_sequence` (lazy :class:`DiskSequence`) and :func:`info`.

Part of the on-disk format (``docs/format.md``; :mod:`mocap_gym.datasets.formats.disk`).
"""

from __future__ import annotations

import os
from collections import OrderedDict
from pathlib import Path

import cv2
import numpy as np

from mocap_gym.body.skeleton import MARKERS
from mocap_gym.datasets.formats.disk_schema import (
    _N_POSE,
    _is_video,
    _read_meta,
    check_ground_truth,
)
from mocap_gym.datasets.formats.video import VideoReader
from mocap_gym.datasets.sequence import Sequence, lru_get

__all__ = ["DiskSequence", "info", "load_sequence"]


class _FrameSource:
    """Reads one camera's frames (PNG/JPG files or a video), lazily, by frame index."""

    def __init__(
        self, root: Path, kind: str, cam: str, storage: str, n_frames: int, size: tuple[int, int]
    ):
        self.kind, self.cam, self.storage, self.n_frames = kind, cam, storage, n_frames
        self.width, self.height = size
        self._video: VideoReader | None = None
        if _is_video(storage):
            self.path = root / kind / f"{cam}.{storage}"
            if not self.path.is_file():
                raise ValueError(f"{self.path}: missing video of camera {cam!r}")
            self._video = VideoReader(self.path)
            self.count = self._video.count
        else:
            self.path = root / kind / cam
            if not self.path.is_dir():
                raise ValueError(f"{self.path}: missing folder of camera {cam!r}")
            self.count = sum(1 for f in os.scandir(self.path) if f.name.endswith("." + storage))

    def read(self, t: int) -> np.ndarray:
        """Frame t: (H, W, 3) uint8 BGR for images, (H, W) uint8 for masks."""
        if self._video is not None:
            img = self._video.read(t)
        else:
            f = self.path / f"{t:06d}.{self.storage}"
            if not f.is_file():
                raise ValueError(f"{f}: missing frame {t} of camera {self.cam!r}")
            flag = cv2.IMREAD_GRAYSCALE if self.kind == "masks" else cv2.IMREAD_UNCHANGED
            img = cv2.imread(str(f), flag)
            if img is None:
                raise ValueError(f"{f}: unreadable image (corrupt or not a {self.storage.upper()})")
        if img.shape[:2] != (self.height, self.width):
            raise ValueError(
                f"{self.path}: frame {t} is {img.shape[1]}x{img.shape[0]}, meta.json says "
                f"{self.width}x{self.height}"
            )
        if self.kind == "masks" and img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        return img

    def close(self) -> None:
        if self._video is not None:
            self._video.close()


class DiskSequence(Sequence):
    """A sequence folder read lazily (see the module docstring).

    ``masks(t)`` (V, H, W) bool and ``images(t)`` (V, H, W, 3) uint8 BGR (or None when the
    folder has no images) decode one frame on demand; the last ``cache_size`` frames of each
    are kept in an LRU cache. ``path`` and ``meta`` (the parsed ``meta.json``) are attributes.
    """

    def __init__(self, path: str | os.PathLike[str], *, cache_size: int = 8) -> None:
        from mocap_gym.cameras import CameraRig

        root = Path(path)
        meta = _read_meta(root)
        self.path = root
        self.meta = meta
        self.cache_size = max(1, int(cache_size))
        rig_path = root / "rig.json"
        if not rig_path.is_file():
            raise ValueError(f"{rig_path}: missing camera rig")
        rig = CameraRig.load(rig_path)
        names = [c.name for c in rig.cameras]
        if names != meta["cameras"]:
            raise ValueError(
                f"{rig_path}: cameras {names} differ from meta.json's 'cameras' {meta['cameras']}"
            )
        w, h = meta["image_size"]
        for c in rig.cameras:
            if (c.width, c.height) != (w, h):
                raise ValueError(
                    f"{rig_path}: camera {c.name!r} is {c.width}x{c.height}, meta.json's "
                    f"'image_size' is {w}x{h}"
                )
        self.rig = rig
        t = meta["n_frames"]
        self._load_ground_truth(root / "ground_truth.npz", t)
        self.name = str(meta.get("name", root.name))
        self.fps = float(meta["fps"])
        self.subject = str(meta.get("subject", "unknown"))
        self.metadata = dict(meta.get("metadata") or {})
        self.mask_storage = (meta.get("masks") or {}).get("storage", "png")
        self.image_storage = None if meta.get("images") is None else meta["images"]["storage"]
        self._mask_src = [
            _FrameSource(root, "masks", c, self.mask_storage, t, (w, h)) for c in names
        ]
        self._image_src = (
            None
            if self.image_storage is None
            else [_FrameSource(root, "images", c, self.image_storage, t, (w, h)) for c in names]
        )
        for srcs in (self._mask_src, self._image_src):
            if not srcs:
                continue
            counts = {s.cam: s.count for s in srcs}
            if len(set(counts.values())) != 1:
                raise ValueError(
                    f"{root}: cameras have different frame counts in {srcs[0].kind}/: {counts}"
                )
            for s in srcs:
                if s.count != t:
                    raise ValueError(
                        f"{s.path}: holds {s.count} frames, meta.json's 'n_frames' is {t}"
                    )
        self._mask_cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._image_cache: OrderedDict[int, np.ndarray] = OrderedDict()

    def _load_ground_truth(self, p: Path, t: int) -> None:
        if not p.is_file():
            raise ValueError(f"{p}: missing ground truth")
        try:
            with np.load(p, allow_pickle=False) as z:
                gt = {k: z[k] for k in z.files}
        except Exception as exc:
            raise ValueError(f"{p}: unreadable ground truth ({exc})") from exc
        expect = {"markers": (t, len(MARKERS), 3), "valid": (t,), "initial_pose": (_N_POSE,)}
        for k, shape in expect.items():
            if k not in gt:
                raise ValueError(f"{p}: missing array {k!r}")
            if gt[k].shape != shape:
                raise ValueError(f"{p}: {k!r} must be {shape} for {t} frames, got {gt[k].shape}")
        if "poses" in gt and gt["poses"].shape != (t, _N_POSE):
            raise ValueError(f"{p}: 'poses' must be {(t, _N_POSE)}, got {gt['poses'].shape}")
        if "has_poses" in self.meta and self.meta["has_poses"] != ("poses" in gt):
            raise ValueError(
                f"{p}: meta.json's 'has_poses' is {self.meta['has_poses']} but the file "
                f"{'holds' if 'poses' in gt else 'lacks'} 'poses'"
            )
        self.markers, self.valid, self.poses, self.initial_pose = check_ground_truth(
            gt["markers"], gt["valid"], gt.get("poses"), gt["initial_pose"], str(p)
        )

    def __len__(self) -> int:
        return int(self.meta["n_frames"])

    @property
    def has_images(self) -> bool:
        return self._image_src is not None

    def _cached(self, cache: OrderedDict, t: int, load) -> np.ndarray:
        return lru_get(cache, t, load, self.cache_size)

    def _load_masks(self, t: int) -> np.ndarray:
        return self._cached(
            self._mask_cache, t, lambda k: np.stack([s.read(k) > 127 for s in self._mask_src])
        )

    def images(self, t: int) -> np.ndarray | None:
        """(V, H, W, 3) uint8 BGR images of frame t (grey PNGs are expanded), or None."""
        t = self._check_frame(t)
        if self._image_src is None:
            return None

        def load(k: int) -> np.ndarray:
            out = []
            for s in self._image_src:  # type: ignore[union-attr]
                img = s.read(k)
                if img.ndim == 2:
                    img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
                elif img.shape[2] == 4:
                    img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
                out.append(img)
            return np.stack(out)

        return self._cached(self._image_cache, t, load)

    def close(self) -> None:
        """Release open videos (reopened on the next read)."""
        for s in [*self._mask_src, *(self._image_src or [])]:
            s.close()

    def __getstate__(self) -> dict:
        state = super().__getstate__()
        state["_mask_cache"] = OrderedDict()
        state["_image_cache"] = OrderedDict()
        return state

    def __repr__(self) -> str:
        return (
            f"DiskSequence({str(self.path)!r}, T={len(self)}, cameras={self.meta['cameras']}, "
            f"masks={self.mask_storage}, images={self.image_storage})"
        )


def load_sequence(path: str | os.PathLike[str], *, cache_size: int = 8) -> DiskSequence:
    """Open a sequence folder lazily; ValueError naming the file if it is missing or malformed."""
    return DiskSequence(path, cache_size=cache_size)


def _folder_size(root: Path) -> int:
    total = 0
    for dirpath, _, files in os.walk(root):
        for f in files:
            total += os.path.getsize(os.path.join(dirpath, f))
    return total


def info(path: str | os.PathLike[str]) -> dict:
    """A JSON-ready summary of a sequence folder (validated as :func:`load_sequence` does)."""
    seq = load_sequence(path, cache_size=1)
    try:
        m = seq.meta
        finite = np.isfinite(seq.markers).all(axis=2)
        return {
            "path": str(seq.path),
            "name": seq.name,
            "format": f"{m['format']} v{m['version']}",
            "n_frames": len(seq),
            "fps": seq.fps,
            "duration_s": len(seq) / seq.fps,
            "cameras": list(m["cameras"]),
            "image_size": list(m["image_size"]),
            "subject": seq.subject,
            "masks": seq.mask_storage,
            "images": seq.image_storage,
            "has_poses": seq.poses is not None,
            "n_valid": int(seq.valid.sum()),
            "markers_known": float(finite.mean()),
            "disk_bytes": _folder_size(seq.path),
            "metadata": seq.metadata,
        }
    finally:
        seq.close()
