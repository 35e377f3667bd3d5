"""Writing sequence folders: :class:`SequenceWriter` and :func:`save_sequence`.

Part of the on-disk format (``docs/format.md``; :mod:`mocap_gym.datasets.formats.disk`). The
writer fills ``NAME.partial/`` and renames it to ``NAME`` only once ``meta.json`` is in place.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from mocap_gym._values import real_array, real_number
from mocap_gym.body.skeleton import MARKERS
from mocap_gym.datasets.formats.disk_schema import (
    _VIDEO_FOURCC,
    FORMAT,
    IMAGE_STORAGES,
    MASK_STORAGES,
    VERSION,
    _is_video,
    check_ground_truth,
)
from mocap_gym.datasets.sequence import Sequence

__all__ = ["SequenceWriter", "save_sequence"]


class SequenceWriter:
    """Write a sequence folder frame by frame; a context manager.

    Usage::

        with SequenceWriter("out/walk", rig, fps=60, subject="S1") as w:
            for t in range(T):
                w.add_frame(t, masks_t, images=images_t)   # (V, H, W) bool, (V, H, W, 3) uint8
            w.set_ground_truth(markers, valid=valid, poses=poses, initial_pose=x0)

    Arguments:

    ==================  ===========  ======================================================
    ``path``            path         the final folder ``NAME`` (its parent is created)
    ``rig``             CameraRig    V cameras, all of one image size (H, W)
    ``fps``             float        frame rate, Hz (> 0)
    ``name``            str          sequence name; default the folder name
    ``subject``         str          recorded subject's name
    ``masks``           str          ``"png"`` (default, lossless), ``"mp4"`` or ``"avi"``
    ``images``          str | None   ``None`` (no images), ``"png"``, ``"jpg"``, ``"mp4"``, ``"avi"``
    ``metadata``        dict         JSON-serialisable extras stored under ``meta["metadata"]``
    ``overwrite``       bool         replace an existing ``NAME`` on success (default False)
    ``jpeg_quality``    int          JPEG quality for ``images="jpg"`` (default 95)
    ==================  ===========  ======================================================

    Frames must be added in order ``0, 1, 2, ...``. On leaving the ``with`` block without an
    exception, :meth:`close` checks that ground truth for exactly the added frames was given,
    writes ``meta.json`` last and renames ``NAME.partial`` to ``NAME``. On an exception the
    ``.partial`` folder is left for inspection (a reader rejects it) and the next writer to the
    same path removes it.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        rig: Any,
        *,
        fps: float,
        name: str | None = None,
        subject: str = "unknown",
        masks: str = "png",
        images: str | None = None,
        metadata: dict | None = None,
        overwrite: bool = False,
        jpeg_quality: int = 95,
    ) -> None:
        self.path = Path(path)
        if self.path.name.endswith(".partial"):
            raise ValueError(f"{self.path}: a sequence name must not end with '.partial'")
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path}: already exists; pass overwrite=True to replace it")
        if masks not in MASK_STORAGES:
            raise ValueError(f"masks storage must be one of {MASK_STORAGES}, got {masks!r}")
        if images is not None and images not in IMAGE_STORAGES:
            raise ValueError(
                f"images storage must be None or one of {IMAGE_STORAGES}, got {images!r}"
            )
        fps = real_number(fps, "fps (Hz)", positive=True)
        if name is not None and not isinstance(name, str):
            raise ValueError(f"name must be a string (or None: the folder name), got {name!r}")
        if not isinstance(subject, str):
            raise ValueError(f"subject must be a string, got {subject!r}")
        if metadata is not None and not isinstance(metadata, dict):
            raise ValueError(f"metadata must be a dict, got {type(metadata).__name__}")
        sizes = {(c.height, c.width) for c in rig.cameras}
        if len(sizes) != 1:
            raise ValueError(f"all cameras must share one image size, got (H, W) {sorted(sizes)}")
        self.rig = rig
        self.height, self.width = sizes.pop()
        self.camera_names = [c.name for c in rig.cameras]
        self.fps = float(fps)
        self.name = name if name is not None else self.path.name
        self.subject = subject
        self.mask_storage = masks
        self.image_storage = images
        self.metadata = dict(metadata or {})
        json.dumps(self.metadata)  # fail now, not after hours of rendering
        self.jpeg_quality = int(jpeg_quality)
        self.overwrite = overwrite
        self.partial = self.path.with_name(self.path.name + ".partial")
        self.n_frames = 0
        self._gt: dict[str, np.ndarray] | None = None
        self._videos: dict[tuple[str, str], cv2.VideoWriter] = {}
        self._closed = False
        if self.partial.exists():  # left by an interrupted run
            shutil.rmtree(self.partial)
        self.partial.mkdir(parents=True)
        rig.save(self.partial / "rig.json")
        for cam in self.camera_names:
            if not _is_video(masks):
                (self.partial / "masks" / cam).mkdir(parents=True)
            if images is not None and not _is_video(images):
                (self.partial / "images" / cam).mkdir(parents=True)
        if _is_video(masks):
            (self.partial / "masks").mkdir()
        if images is not None and _is_video(images):
            (self.partial / "images").mkdir()

    # -------------------------------------------------------------- context manager
    def __enter__(self) -> SequenceWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self._release_videos()
            self._closed = True

    # -------------------------------------------------------------- frames
    def _video(self, kind: str, cam: str, storage: str) -> cv2.VideoWriter:
        key = (kind, cam)
        if key not in self._videos:
            p = self.partial / kind / f"{cam}.{storage}"
            vw = cv2.VideoWriter(
                str(p), cv2.VideoWriter_fourcc(*_VIDEO_FOURCC[storage]), self.fps,
                (self.width, self.height), True,
            )  # fmt: skip
            if not vw.isOpened():
                raise ValueError(f"{p}: OpenCV cannot write {storage} video here (no codec?)")
            self._videos[key] = vw
        return self._videos[key]

    def add_frame(self, t: int, masks: np.ndarray, images: np.ndarray | None = None) -> None:
        """Append frame ``t`` (must equal the number of frames written so far).

        masks: (V, H, W) bool or 0/non-zero; images: (V, H, W, 3) or (V, H, W) uint8 (BGR, as
        OpenCV), required when the writer stores images, refused otherwise.
        """
        if self._closed:
            raise ValueError(f"{self.partial}: writer is closed")
        if int(t) != self.n_frames:
            raise ValueError(
                f"frames must be added in order: expected frame {self.n_frames}, got {t}"
            )
        v, h, w = len(self.camera_names), self.height, self.width
        masks = np.asarray(masks)
        if masks.shape != (v, h, w):
            raise ValueError(f"frame {t}: masks must be (V, H, W) = {(v, h, w)}, got {masks.shape}")
        if (images is None) != (self.image_storage is None):
            raise ValueError(
                f"frame {t}: images given but the writer has images=None"
                if images is not None
                else f"frame {t}: the writer stores images ({self.image_storage}); pass images="
            )
        if images is not None:
            images = np.asarray(images)
            if (
                images.dtype != np.uint8
                or images.shape[:3] != (v, h, w)
                or images.ndim not in (3, 4)
            ):
                raise ValueError(
                    f"frame {t}: images must be uint8 (V, H, W[, 3]) with (V, H, W) = {(v, h, w)}, "
                    f"got {images.dtype} {images.shape}"
                )
        m8 = np.where(masks != 0, np.uint8(255), np.uint8(0))
        for i, cam in enumerate(self.camera_names):
            if _is_video(self.mask_storage):
                self._video("masks", cam, self.mask_storage).write(
                    cv2.cvtColor(m8[i], cv2.COLOR_GRAY2BGR)
                )
            else:
                _imwrite(self.partial / "masks" / cam / f"{t:06d}.png", m8[i], bilevel=True)
            if images is not None:
                img = images[i]
                st = self.image_storage
                assert st is not None
                if _is_video(st):
                    if img.ndim == 2:
                        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
                    self._video("images", cam, st).write(np.ascontiguousarray(img))
                else:
                    params = [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality] if st == "jpg" else []
                    _imwrite(self.partial / "images" / cam / f"{t:06d}.{st}", img, params=params)
        self.n_frames += 1

    def set_ground_truth(
        self,
        markers: np.ndarray,
        *,
        valid: np.ndarray | None = None,
        poses: np.ndarray | None = None,
        initial_pose: np.ndarray | None = None,
    ) -> None:
        """Ground truth of all frames: markers (T, 15, 3) mm, valid (T,) bool (default: markers
        finite), poses (T, 51) or None, initial_pose (51,) (default ``poses[0]``)."""
        markers = real_array(markers, "markers (mm)", (None, len(MARKERS), 3), allow_nan=True)
        if valid is None:
            valid = np.all(np.isfinite(markers), axis=(1, 2))
        elif np.asarray(valid).dtype != np.bool_:
            raise ValueError(f"valid must be a bool array, got dtype {np.asarray(valid).dtype}")
        if initial_pose is None:
            if poses is None:
                raise ValueError("initial_pose is required when poses are not given")
            initial_pose = np.asarray(poses)[0]
        m, v, ps, x0 = check_ground_truth(markers, valid, poses, initial_pose, "ground truth")
        gt = {"markers": m, "valid": v, "initial_pose": x0}
        if ps is not None:
            gt["poses"] = ps
        self._gt = gt

    # -------------------------------------------------------------- closing
    def _release_videos(self) -> None:
        for vw in self._videos.values():
            vw.release()
        self._videos.clear()

    def close(self) -> Path:
        """Finish: write ground truth and ``meta.json``, rename ``.partial`` to the final path."""
        if self._closed:
            return self.path
        self._release_videos()
        if self.n_frames == 0:
            raise ValueError(f"{self.partial}: no frames were added")
        if self._gt is None:
            raise ValueError(f"{self.partial}: set_ground_truth() was not called before close()")
        if self._gt["markers"].shape[0] != self.n_frames:
            raise ValueError(
                f"{self.partial}: ground truth has {self._gt['markers'].shape[0]} frames, "
                f"{self.n_frames} frames were added"
            )
        np.savez(self.partial / "ground_truth.npz", **self._gt)
        meta = {
            "format": FORMAT,
            "version": VERSION,
            "name": self.name,
            "fps": self.fps,
            "n_frames": self.n_frames,
            "cameras": self.camera_names,
            "subject": self.subject,
            "image_size": [self.width, self.height],
            "units": "mm",
            "masks": {"storage": self.mask_storage},
            "images": None if self.image_storage is None else {"storage": self.image_storage},
            "has_poses": "poses" in self._gt,
            "metadata": self.metadata,
            "complete": True,
        }
        tmp = self.partial / "meta.json.tmp"
        tmp.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, self.partial / "meta.json")
        if self.path.exists():
            if not self.overwrite:
                raise FileExistsError(f"{self.path}: appeared while writing; not overwritten")
            old = self.path.with_name(f"{self.path.name}.old-{uuid.uuid4().hex[:8]}")
            os.rename(self.path, old)
            os.rename(self.partial, self.path)
            shutil.rmtree(old)
        else:
            os.rename(self.partial, self.path)
        self._closed = True
        return self.path


def _imwrite(
    path: Path, img: np.ndarray, *, bilevel: bool = False, params: list | None = None
) -> None:
    params = list(params or [])
    if bilevel:
        params += [cv2.IMWRITE_PNG_BILEVEL, 1]
    if not cv2.imwrite(str(path), img, params):
        raise ValueError(f"{path}: OpenCV could not write the image")


def save_sequence(
    seq: Sequence,
    path: str | os.PathLike[str],
    *,
    masks: str = "png",
    images: str | None = None,
    overwrite: bool = False,
    progress: bool = False,
) -> Path:
    """Write any :class:`Sequence` to ``path`` in this format; returns the path.

    Images are written when ``images`` is a storage name and the sequence has an ``images(t)``
    method returning (V, H, W[, 3]) uint8.
    """
    from tqdm import tqdm

    if images is not None and not callable(getattr(seq, "images", None)):
        raise ValueError(f"sequence {seq.name!r} has no images; pass images=None")
    with SequenceWriter(
        path, seq.rig, fps=seq.fps, name=seq.name, subject=seq.subject, masks=masks,
        images=images, metadata=seq.metadata, overwrite=overwrite,
    ) as w:  # fmt: skip
        for t in tqdm(range(len(seq)), desc=f"writing {seq.name}", disable=not progress):
            w.add_frame(t, seq.masks(t), None if images is None else seq.images(t))  # type: ignore[attr-defined]
        w.set_ground_truth(
            seq.markers, valid=seq.valid, poses=seq.poses, initial_pose=seq.initial_pose
        )
    return Path(path)
