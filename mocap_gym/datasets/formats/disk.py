"""The on-disk sequence format: writer, lazy reader, summary. Specification: ``docs/format.md``.

A sequence is a folder::

    NAME/
      meta.json            written LAST; {"format": "mocap_gym.sequence", "version": 1, ...,
                           "complete": true}
      rig.json             the camera rig (mocap_gym.cameras.CameraRig JSON format)
      ground_truth.npz     markers (T, 15, 3) float64 mm (NaN = unknown), valid (T,) bool,
                           initial_pose (51,) float64, optional poses (T, 51) float64
      masks/{cam}/{t:06d}.png     (default) uint8 0/255, one per camera and frame
      masks/{cam}.mp4|.avi        or one video per camera (lossy: thresholded at 128 on read)
      images/{cam}/{t:06d}.png|.jpg   optional camera images (BGR as OpenCV writes them)
      images/{cam}.mp4|.avi           or one video per camera

:class:`SequenceWriter` writes into ``NAME.partial/`` and renames it to ``NAME`` only when it is
closed without an exception, after ``meta.json`` (with ``"complete": true``) is in place, so an
interrupted generation never leaves a folder that :func:`load_sequence` accepts.

:func:`load_sequence` returns a :class:`DiskSequence`: ground truth is loaded at once (a few
floats a frame), masks and images are decoded on demand, one frame at a time, and only the last
``cache_size`` frames are kept (memory independent of the sequence length).

Errors (missing or incomplete ``meta.json``, a version newer than this reader, a field of the
wrong type or value (``fps`` not a positive finite number, an ``image_size`` that is not two
positive integers, repeated camera names, a key repeated in one JSON object), a missing camera
folder or video, cameras with different frame counts, an unreadable PNG or video, malformed
ground truth (:func:`check_ground_truth`: not real numbers, inf, NaN in a frame marked valid,
``valid`` not bool)) raise ``ValueError`` naming the file and the problem.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import uuid
from collections import OrderedDict
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from mocap_gym._values import real_array, real_number
from mocap_gym.body.skeleton import MARKERS
from mocap_gym.cameras.rig import read_json_strict
from mocap_gym.datasets.sequence import Sequence, lru_get
from mocap_gym.datasets.video import VideoReader

__all__ = [
    "FORMAT",
    "IMAGE_STORAGES",
    "MASK_STORAGES",
    "VERSION",
    "DiskSequence",
    "SequenceWriter",
    "check_ground_truth",
    "info",
    "load_sequence",
    "save_sequence",
]

FORMAT = "mocap_gym.sequence"
#: Version written by this module; readers accept this version and older ones.
VERSION = 1
#: How masks can be stored: PNG files (lossless, default) or one video per camera (lossy).
MASK_STORAGES = ("png", "mp4", "avi")
#: How camera images can be stored.
IMAGE_STORAGES = ("png", "jpg", "mp4", "avi")
_VIDEO_FOURCC = {"mp4": "mp4v", "avi": "MJPG"}
_N_POSE = 51


def _is_video(storage: str) -> bool:
    return storage in _VIDEO_FOURCC


# ----------------------------------------------------------------------------------- writing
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


def check_ground_truth(
    markers: np.ndarray,
    valid: np.ndarray,
    poses: np.ndarray | None,
    initial_pose: np.ndarray,
    source: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """Validate ground truth of T frames; returns float64/bool copies.

    ``markers`` (T, 15, 3) mm: real numbers, NaN (unknown) allowed only in frames with
    ``valid`` False, never inf; ``valid`` (T,) bool (a bool array, not 0/1 numbers); ``poses``
    (T, 51) or None and ``initial_pose`` (51,): finite in valid frames (``poses`` may be NaN in
    invalid ones). ``ValueError`` naming ``source``, the array and the first bad frame.
    """
    n_markers = len(MARKERS)
    m = real_array(markers, f"{source}: 'markers' (mm)", (None, n_markers, 3), allow_nan=True)
    t = m.shape[0]
    valid = np.asarray(valid)
    if valid.dtype != np.bool_:
        raise ValueError(f"{source}: 'valid' must be a bool array, got dtype {valid.dtype}")
    if valid.shape != (t,):
        raise ValueError(f"{source}: 'valid' must have shape ({t},), got {valid.shape}")
    unknown = np.isnan(m).any(axis=(1, 2)) & valid
    if unknown.any():
        k = int(np.argmax(unknown))
        raise ValueError(
            f"{source}: 'markers' hold NaN in frame {k}, which 'valid' marks valid (a frame with "
            "unknown markers must be flagged invalid)"
        )
    out_poses = None
    if poses is not None:
        out_poses = real_array(poses, f"{source}: 'poses'", (t, _N_POSE), allow_nan=True)
        bad = np.isnan(out_poses).any(axis=1) & valid
        if bad.any():
            raise ValueError(
                f"{source}: 'poses' hold NaN in frame {int(np.argmax(bad))}, which is marked valid"
            )
    x0 = real_array(initial_pose, f"{source}: 'initial_pose'", (_N_POSE,))
    return m, valid.copy(), out_poses, x0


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


# ----------------------------------------------------------------------------------- reading
def _read_meta(root: Path) -> dict:
    p = root / "meta.json"
    if root.name.endswith(".partial"):
        raise ValueError(
            f"{root}: an unfinished sequence (its writer was interrupted); regenerate it"
        )
    hint = ""
    if root.with_name(root.name + ".partial").exists():
        hint = f" (found {root.name}.partial: an interrupted write; regenerate it)"
    if not root.is_dir():
        raise ValueError(f"{root}: not a folder; expected a {FORMAT} sequence folder{hint}")
    if not p.is_file():
        raise ValueError(f"{p}: missing; {root} is not a complete {FORMAT} sequence{hint}")
    meta = read_json_strict(p)
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise ValueError(f"{p}: field 'format' must be {FORMAT!r}, got {got!r}")
    version = meta.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ValueError(f"{p}: field 'version' must be a positive integer, got {version!r}")
    if version > VERSION:
        raise ValueError(
            f"{p}: format version {version} is newer than this reader (reads <= {VERSION}); "
            f"upgrade mocap_gym"
        )
    if meta.get("complete") is not True:
        raise ValueError(f"{p}: the sequence is marked incomplete ('complete' is not true)")
    for key, typ in (
        ("n_frames", int),
        ("cameras", list),
        ("fps", int | float),
        ("image_size", list),
    ):
        if key not in meta or not isinstance(meta[key], typ) or isinstance(meta[key], bool):
            raise ValueError(f"{p}: field {key!r} missing or of the wrong type ({meta.get(key)!r})")
    if meta["n_frames"] < 1:
        raise ValueError(f"{p}: 'n_frames' must be >= 1, got {meta['n_frames']}")
    fps = meta["fps"]
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(
            f"{p}: field 'fps' must be a positive, finite frame rate (Hz), got {fps!r}"
        )
    size = meta["image_size"]
    if len(size) != 2 or any(isinstance(x, bool) or not isinstance(x, int) or x < 1 for x in size):
        raise ValueError(
            f"{p}: field 'image_size' must be [width, height], two positive integers, got {size!r}"
        )
    cams = meta["cameras"]
    if (
        not cams
        or any(not isinstance(c, str) or not c for c in cams)
        or len(set(cams)) != len(cams)
    ):
        raise ValueError(
            f"{p}: field 'cameras' must be a non-empty list of distinct camera names, got {cams!r}"
        )
    for key in ("name", "subject"):
        if key in meta and not isinstance(meta[key], str):
            raise ValueError(f"{p}: field {key!r} must be a string, got {meta[key]!r}")
    if "units" in meta and meta["units"] != "mm":
        raise ValueError(f"{p}: field 'units' must be 'mm', got {meta['units']!r}")
    if "has_poses" in meta and not isinstance(meta["has_poses"], bool):
        raise ValueError(f"{p}: field 'has_poses' must be true or false, got {meta['has_poses']!r}")
    if meta.get("metadata") is not None and not isinstance(meta["metadata"], dict):
        raise ValueError(f"{p}: field 'metadata' must be an object, got {meta['metadata']!r}")
    for key in ("masks", "images"):
        if meta.get(key) is not None and not isinstance(meta[key], dict):
            raise ValueError(
                f'{p}: field {key!r} must be an object {{"storage": ...}}, got {meta[key]!r}'
            )
    storage = (meta.get("masks") or {}).get("storage", "png")
    if storage not in MASK_STORAGES:
        raise ValueError(f"{p}: masks storage must be one of {MASK_STORAGES}, got {storage!r}")
    if meta.get("images") is not None:
        ist = meta["images"].get("storage") if isinstance(meta["images"], dict) else None
        if ist not in IMAGE_STORAGES:
            raise ValueError(f"{p}: images storage must be one of {IMAGE_STORAGES}, got {ist!r}")
    return meta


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
