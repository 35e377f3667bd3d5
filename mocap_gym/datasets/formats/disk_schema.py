"""What a sequence folder must hold: its constants, ``meta.json`` and ground-truth checks.

Part of the on-disk format (``docs/format.md``; :mod:`mocap_gym.datasets.formats.disk`): the
writer (:mod:`~mocap_gym.datasets.formats.disk_write`) and the reader
(:mod:`~mocap_gym.datasets.formats.disk_read`) validate with the same functions, so a folder the
writer produces is one the reader accepts.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mocap_gym._values import real_array
from mocap_gym.body.skeleton import MARKERS
from mocap_gym.cameras.rig import read_json_strict

__all__ = ["FORMAT", "IMAGE_STORAGES", "MASK_STORAGES", "VERSION", "check_ground_truth"]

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
