"""Rigs from (and to) the calibration files of two markerless mocap pipelines.

Both pipelines store OpenCV's pinhole model, world -> camera ``Xc = R X + T`` with ``R`` a
Rodrigues vector, translations in **metres**; they are imported into :class:`CameraRig`s in
millimetres with Bouguet's model (``kc = [k1, k2, p1, p2, k3]``; OpenCV's order, so the
coefficients carry over unchanged; the skew ``K[0, 1]`` becomes ``alpha_c = K[0, 1] / K[0, 0]``).
The world axes are kept as the file has them (our scenes are Z up; a calibration made on a
floor board usually is too).

Pose2Sim ``Calib.toml``
-----------------------
A TOML file with one table per camera (any table name, e.g. ``[cam_01]``)::

    [cam_01]
    name = "cam_01"
    size = [ 1920.0, 1080.0]                    # [width, height], pixels
    matrix = [ [ fx, 0.0, cx], [ 0.0, fy, cy], [ 0.0, 0.0, 1.0]]
    distortions = [ k1, k2, p1, p2]             # 4 (or 5 with k3) OpenCV coefficients
    rotation = [ rx, ry, rz]                    # Rodrigues vector, radians, world -> camera
    translation = [ tx, ty, tz]                 # metres
    fisheye = false

The tables ``metadata``, ``capture_volume``, ``charuco`` and ``checkerboard`` are not cameras and
are skipped. ``fisheye = true`` (OpenCV's fisheye model) is refused: Bouguet's model cannot
represent it. Every camera key above is required except ``fisheye``; other keys are an error.

EasyMocap ``intri.yml`` / ``extri.yml``
---------------------------------------
OpenCV ``FileStorage`` YAML (read and written with ``cv2.FileStorage``). Both files hold
``names``, the list of camera names. ``intri.yml`` holds per camera ``K_{name}`` (3, 3),
``dist_{name}`` (or ``D_{name}``) with 4 or 5 coefficients, and optionally the image size
``H_{name}``, ``W_{name}`` (pixels; when missing, pass ``image_size``). ``extri.yml`` holds
``R_{name}`` (Rodrigues vector (3, 1), radians), ``Rot_{name}`` (the same rotation as a (3, 3)
matrix; either suffices, both must agree) and ``T_{name}`` (3, 1) metres.

Errors: a malformed file raises ``ValueError`` naming the file, the camera and the field, what
was expected and what came.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from mocap_gym._values import real_array
from mocap_gym.cameras.camera import Camera, check_rotation
from mocap_gym.cameras.rig import CameraRig

__all__ = [
    "MM_PER_M",
    "POSE2SIM_SKIPPED_TABLES",
    "load_easymocap",
    "load_pose2sim_calib",
    "save_easymocap",
    "save_pose2sim_calib",
]

#: Millimetres per metre: both pipelines store translations in metres, rigs hold millimetres.
MM_PER_M = 1000.0
#: Top-level tables of a Pose2Sim ``Calib.toml`` that are not cameras.
POSE2SIM_SKIPPED_TABLES = ("metadata", "capture_volume", "charuco", "checkerboard")
_POSE2SIM_REQUIRED = ("name", "size", "matrix", "distortions", "rotation", "translation")
_POSE2SIM_KEYS = (*_POSE2SIM_REQUIRED, "fisheye")
_YAML_NAME = re.compile(r"^[A-Za-z0-9_-]+$")


def _image_size(value: Any, what: str) -> tuple[int, int]:
    """``[width, height]`` as positive integers (integral floats such as ``1920.0`` allowed)."""
    size = real_array(value, what, (2,))
    if np.any(size <= 0) or np.any(size != np.round(size)):
        raise ValueError(f"{what} must be two positive integers [width, height], got {value!r}")
    return int(size[0]), int(size[1])


def _camera_from_opencv(
    where: str,
    name: str,
    K: Any,
    dist: Any,
    rvec: Any,
    t_m: Any,
    size: tuple[int, int],
) -> Camera:
    """A Camera from OpenCV parameters with the translation in metres; errors prefixed."""
    try:
        t_mm = real_array(t_m, "field 'translation' (metres)", None).ravel() * MM_PER_M
        return Camera.from_opencv(K, dist, rvec, t_mm, size[0], size[1], name)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from exc


# ----------------------------------------------------------------------------- Pose2Sim
def load_pose2sim_calib(path: str | os.PathLike[str]) -> CameraRig:
    """Read a Pose2Sim ``Calib.toml`` (see the module docstring) into a rig in mm.

    Cameras keep the file's order; their names are the ``name`` fields.
    """
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ValueError(f"{p}: not UTF-8 text ({exc})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{p}: not valid TOML ({exc})") from exc
    cameras = []
    for key, table in data.items():
        if key in POSE2SIM_SKIPPED_TABLES:
            continue
        where = f"{p}: [{key}]"
        if not isinstance(table, dict):
            raise ValueError(
                f"{where}: top-level entries must be camera tables (or one of "
                f"{list(POSE2SIM_SKIPPED_TABLES)}), got {type(table).__name__} {table!r}"
            )
        missing = [k for k in _POSE2SIM_REQUIRED if k not in table]
        if missing:
            raise ValueError(
                f"{where}: missing key(s) {missing}; required {list(_POSE2SIM_REQUIRED)}"
            )
        unknown = sorted(set(table) - set(_POSE2SIM_KEYS))
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {unknown}; expected {list(_POSE2SIM_KEYS)}")
        fisheye = table.get("fisheye", False)
        if not isinstance(fisheye, bool):
            raise ValueError(f"{where}: 'fisheye' must be true or false, got {fisheye!r}")
        if fisheye:
            raise ValueError(
                f"{where}: fisheye = true (OpenCV's fisheye model) cannot be represented by "
                "Bouguet's model; recalibrate with the pinhole model"
            )
        name = table["name"]
        if not isinstance(name, str) or not name:
            raise ValueError(f"{where}: 'name' must be a non-empty string, got {name!r}")
        size = _image_size(table["size"], f"{where}: 'size'")
        rvec = real_array(table["rotation"], f"{where}: 'rotation' (Rodrigues vector)", (3,))
        cameras.append(
            _camera_from_opencv(
                where, name, table["matrix"], table["distortions"], rvec, table["translation"], size
            )
        )
    if not cameras:
        raise ValueError(f"{p}: no camera tables (a Pose2Sim Calib.toml has one per camera)")
    try:
        return CameraRig(tuple(cameras))
    except ValueError as exc:
        raise ValueError(f"{p}: {exc}") from exc


def _toml_list(values: Any) -> str:
    """A TOML array of floats, nested like ``values``, numbers in shortest round-trip form."""
    if isinstance(values, np.ndarray):
        values = values.tolist()
    if isinstance(values, list | tuple):
        return "[ " + ", ".join(_toml_list(v) for v in values) + "]"
    return repr(float(values))


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def save_pose2sim_calib(rig: CameraRig, path: str | os.PathLike[str]) -> Path:
    """Write ``rig`` as a Pose2Sim ``Calib.toml`` (translations in metres); returns the path.

    Tables are named ``cam_01``, ``cam_02``, ... in rig order, ``name`` holds the camera's name.
    ``distortions`` has 4 values when ``k3 == 0`` (as Pose2Sim writes them), else 5. The skew is
    kept in ``matrix[0][1] = fx * alpha_c``.
    """
    parts = []
    for i, cam in enumerate(rig, start=1):
        K, dist, rvec, tvec = cam.to_opencv()
        dist = dist[:4] if dist[4] == 0 else dist
        parts.append(
            f"[cam_{i:02d}]\n"
            f"name = {_toml_string(cam.name)}\n"
            f"size = {_toml_list([cam.width, cam.height])}\n"
            f"matrix = {_toml_list(K)}\n"
            f"distortions = {_toml_list(dist)}\n"
            f"rotation = {_toml_list(rvec)}\n"
            f"translation = {_toml_list(tvec / MM_PER_M)}\n"
            "fisheye = false\n"
        )
    parts.append("[metadata]\nadjusted = false\nerror = 0.0\n")
    p = Path(path)
    p.write_text("\n".join(parts), encoding="utf-8")
    return p


# ----------------------------------------------------------------------------- EasyMocap
def _open_storage(path: Path) -> Any:
    import cv2

    if not path.is_file():
        raise ValueError(f"{path}: missing EasyMocap calibration file")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:  # a parse error may come wrapped in SystemError
        raise ValueError(f"{path}: not an OpenCV FileStorage YAML file ({exc})") from exc
    if not fs.isOpened():
        raise ValueError(f"{path}: OpenCV cannot open it as a FileStorage file")
    return fs


def _storage_names(fs: Any, path: Path) -> list[str]:
    node = fs.getNode("names")
    if node.empty() or not node.isSeq() or node.size() == 0:
        raise ValueError(f"{path}: field 'names' must be a non-empty list of camera names")
    names = []
    for i in range(node.size()):
        item = node.at(i)
        if item.isString() and item.string():
            names.append(item.string())
        elif item.isInt():  # EasyMocap also reads integer names (e.g. - 1)
            names.append(str(int(item.real())))
        else:
            raise ValueError(f"{path}: 'names' item {i} must be a string, got a non-string node")
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"{path}: 'names' lists {dupes} more than once")
    return names


def _storage_mat(
    fs: Any, path: Path, key: str, shapes: Sequence[tuple[int, int]], required: bool = True
) -> np.ndarray | None:
    node = fs.getNode(key)
    if node.empty() or node.isNone():
        if required:
            raise ValueError(f"{path}: missing field {key!r}")
        return None
    import cv2

    try:
        mat = node.mat() if node.isMap() else None
    except (cv2.error, SystemError) as exc:  # rows x cols disagreeing with data, an unknown dt, ...
        raise ValueError(f"{path}: field {key!r} is a malformed !!opencv-matrix ({exc})") from exc
    if mat is None:
        raise ValueError(f"{path}: field {key!r} must be an !!opencv-matrix, got another node")
    arr = real_array(np.asarray(mat), f"{path}: field {key!r}")
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.shape not in shapes:
        raise ValueError(
            f"{path}: field {key!r} must have shape one of {list(shapes)}, got {arr.shape}"
        )
    return arr


def _storage_int(fs: Any, path: Path, key: str) -> int | None:
    node = fs.getNode(key)
    if node.empty() or node.isNone():
        return None
    if not node.isInt():
        raise ValueError(f"{path}: field {key!r} must be an integer (pixels)")
    return int(node.real())


def load_easymocap(
    intri: str | os.PathLike[str],
    extri: str | os.PathLike[str],
    image_size: tuple[int, int] | None = None,
) -> CameraRig:
    """Read EasyMocap's ``intri.yml`` and ``extri.yml`` (see the module docstring) into a rig.

    Cameras are taken in the order of ``intri.yml``'s ``names``; ``extri.yml`` must list the same
    cameras. ``image_size`` ``(width, height)`` pixels is used for cameras without ``W_``/``H_``
    (it is an error when a camera has neither).
    """
    pi, pe = Path(intri), Path(extri)
    fi, fe = _open_storage(pi), _open_storage(pe)
    try:
        names = _storage_names(fi, pi)
        names_e = _storage_names(fe, pe)
        if sorted(names) != sorted(names_e):
            raise ValueError(f"{pe}: 'names' {names_e} differ from {pi}'s 'names' {names}")
        default = None if image_size is None else _image_size(image_size, "image_size")
        cameras = []
        for name in names:
            K = _storage_mat(fi, pi, f"K_{name}", [(3, 3)])
            dist = _storage_mat(fi, pi, f"dist_{name}", [(1, 5), (5, 1), (1, 4), (4, 1)], False)
            if dist is None:
                dist = _storage_mat(fi, pi, f"D_{name}", [(1, 5), (5, 1), (1, 4), (4, 1)], False)
            if dist is None:
                raise ValueError(f"{pi}: missing field 'dist_{name}' (or 'D_{name}')")
            w, h = _storage_int(fi, pi, f"W_{name}"), _storage_int(fi, pi, f"H_{name}")
            if w is None or h is None:
                if default is None:
                    raise ValueError(
                        f"{pi}: camera {name!r} has no 'W_{name}'/'H_{name}' image size; "
                        "pass image_size=(width, height)"
                    )
                w, h = default
            size = _image_size([w, h], f"{pi}: 'W_{name}', 'H_{name}'")
            rvec = _storage_mat(fe, pe, f"R_{name}", [(3, 1), (1, 3)], False)
            rot = _storage_mat(fe, pe, f"Rot_{name}", [(3, 3)], False)
            if rvec is None and rot is None:
                raise ValueError(f"{pe}: missing field 'R_{name}' (or 'Rot_{name}')")
            R = _rotation_of(pe, name, rvec, rot)
            T = _storage_mat(fe, pe, f"T_{name}", [(3, 1), (1, 3)])
            cameras.append(_camera_from_opencv(f"{pi} / {pe}", name, K, dist, R, T, size))
    finally:
        fi.release()
        fe.release()
    try:
        return CameraRig(tuple(cameras))
    except ValueError as exc:
        raise ValueError(f"{pi}: {exc}") from exc


def _rotation_of(
    path: Path, name: str, rvec: np.ndarray | None, rot: np.ndarray | None
) -> np.ndarray:
    """The rotation matrix from ``R_`` (Rodrigues) and/or ``Rot_``; both must agree (1e-4)."""
    import cv2

    from_vec = None if rvec is None else cv2.Rodrigues(rvec.reshape(3, 1))[0]
    if rot is not None:
        check_rotation(rot, f"{path}: field 'Rot_{name}'")
        if from_vec is not None and np.max(np.abs(from_vec - rot)) > 1e-4:
            raise ValueError(
                f"{path}: 'R_{name}' (Rodrigues) and 'Rot_{name}' disagree by "
                f"{np.max(np.abs(from_vec - rot)):.3g} (tolerance 1e-4)"
            )
        return rot
    if from_vec is None:
        raise ValueError(f"{path}: missing field 'R_{name}' (or 'Rot_{name}')")
    return from_vec


def save_easymocap(
    rig: CameraRig, intri: str | os.PathLike[str], extri: str | os.PathLike[str]
) -> tuple[Path, Path]:
    """Write ``rig`` as EasyMocap's ``intri.yml`` / ``extri.yml`` (translations in metres).

    Camera names become YAML keys (``K_BW1``), so they must consist of letters, digits, ``_`` and
    ``-``. Returns the two paths.
    """
    import cv2

    for cam in rig:
        if not _YAML_NAME.match(cam.name):
            raise ValueError(
                f"camera name {cam.name!r} cannot be an EasyMocap key (letters, digits, _ and - only)"
            )
    pi, pe = Path(intri), Path(extri)
    fi = cv2.FileStorage(str(pi), cv2.FILE_STORAGE_WRITE)
    fe = cv2.FileStorage(str(pe), cv2.FILE_STORAGE_WRITE)
    try:
        for fs in (fi, fe):
            fs.startWriteStruct("names", cv2.FileNode_SEQ)
            for cam in rig:
                fs.write("", cam.name)
            fs.endWriteStruct()
        for cam in rig:
            K, dist, rvec, tvec = cam.to_opencv()
            fi.write(f"K_{cam.name}", K)
            fi.write(f"dist_{cam.name}", dist.reshape(1, 5))
            fi.write(f"H_{cam.name}", int(cam.height))
            fi.write(f"W_{cam.name}", int(cam.width))
            fe.write(f"R_{cam.name}", rvec.reshape(3, 1))
            fe.write(f"Rot_{cam.name}", np.ascontiguousarray(cam.R))
            fe.write(f"T_{cam.name}", (tvec / MM_PER_M).reshape(3, 1))
    finally:
        fi.release()
        fe.release()
    return pi, pe
