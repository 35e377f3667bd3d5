"""Export a tracked motion: CSV of joint and marker positions, BVH of the joint angles, and the
15 HumanEva virtual joints as marker trajectories in TRC (OpenSim) and C3D.

TRC (OpenSim's "Track Row Column" text format, tab separated) as written by :func:`export_trc`::

    PathFileType  4  (X/Y/Z)  walk.trc
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    60.0  60.0  T  15  mm  60.0  1  T
    Frame#  Time  pelvis      thorax      ...           (each name over its three columns)
                  X1  Y1  Z1  X2  Y2  Z2  ...
    <blank line>
    1  0.000000  x  y  z  x  y  z  ...                   (one row per frame, mm, 6 decimals)

Frames are numbered from ``first_frame`` (1 by default), time is ``(frame - first_frame) / fps``
seconds; unknown (NaN) coordinates are left empty, as OpenSim reads them. Coordinates are in the
world frame of the tracking (millimetres, Z up); ``y_up=True`` turns them to OpenSim's Y-up
convention (``(x, y, z) -> (x, z, -y)``). C3D files (:func:`export_c3d`) are written through the
``c3d`` package (:func:`mocap_gym.datasets.formats.c3d.write_c3d`): float32 mm, one point per marker,
NaN written as invalid.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mocap_gym._values import real_array, real_number
from mocap_gym.body.mesh import BodyModel
from mocap_gym.body.skeleton import JOINTS, MARKERS


def joint_positions_table(body: BodyModel, poses: np.ndarray, frames: np.ndarray | None = None):
    """A DataFrame, one row per frame: ``frame``, then ``<joint>_x/_y/_z`` for the 16 joints and
    ``<marker>_x/_y/_z`` for the 15 HumanEva virtual joints, in mm (world frame, Z up)."""
    import pandas as pd

    poses = np.asarray(poses, dtype=np.float64)
    _, pos = body.forward(poses)
    markers = body.markers(poses)
    cols: dict[str, np.ndarray] = {
        "frame": np.arange(len(poses)) if frames is None else np.asarray(frames)
    }
    for names, arr in ((JOINTS, pos), (MARKERS, markers)):
        for i, name in enumerate(names):
            for a, axis in enumerate("xyz"):
                cols[f"{name}_{axis}"] = arr[:, i, a]
    return pd.DataFrame(cols)


def export_csv(path: str | Path, body: BodyModel, poses: np.ndarray, frames=None) -> Path:
    """Write :func:`joint_positions_table` to ``path`` (CSV, mm)."""
    path = Path(path)
    joint_positions_table(body, poses, frames).to_csv(path, index=False, float_format="%.3f")
    return path


def export_bvh(path: str | Path, body: BodyModel, poses: np.ndarray, fps: float) -> Path:
    """Write the tracked joint angles as BVH (our 16-joint skeleton, ZYX channels, mm)."""
    from mocap_gym.datasets.motion.bvh import write_bvh

    path = Path(path)
    write_bvh(path, np.asarray(poses, dtype=np.float64), body.skeleton, fps)
    return path


# ----------------------------------------------------------------------------- TRC and C3D
def marker_trajectories(result_or_markers: Any, body: BodyModel | None = None) -> np.ndarray:
    """Marker positions (T, P, 3) mm from what the exporters accept.

    ``result_or_markers``: a :class:`~mocap_gym.tracking.tracker.TrackResult` or full poses
    (T, 51) (both need ``body``, the tracking model: its 15 virtual joints are computed), or
    marker positions (T, P, 3) mm directly (NaN = unknown).
    """
    poses = getattr(result_or_markers, "poses", None)
    if poses is None:
        arr = np.asarray(result_or_markers)
        if arr.ndim == 2 and arr.shape[1] == 51:
            poses = arr
    if poses is not None:
        if body is None:
            raise ValueError(
                "body (the tracking model, e.g. SequenceProblem.body) is needed to turn poses into markers"
            )
        return body.markers(real_array(poses, "poses (radians, mm)", (None, 51)))
    return real_array(result_or_markers, "markers (mm)", (None, None, 3), allow_nan=True)


def _export_args(
    result_or_markers: Any, fps: float, names: Sequence[str], body: BodyModel | None, y_up: bool
) -> tuple[np.ndarray, float, list[str]]:
    markers = marker_trajectories(result_or_markers, body)
    fps = real_number(fps, "fps (Hz)", positive=True)
    names = list(names)
    if len(names) != markers.shape[1]:
        raise ValueError(
            f"{markers.shape[1]} markers need {markers.shape[1]} names, got {len(names)}"
        )
    if len(markers) == 0:
        raise ValueError("nothing to export: 0 frames")
    for n in names:
        if not isinstance(n, str) or not n or any(c.isspace() for c in n):
            raise ValueError(f"marker names must be non-empty strings without spaces, got {n!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"marker names must be distinct, got {names}")
    if y_up:
        markers = np.stack([markers[..., 0], markers[..., 2], -markers[..., 1]], axis=-1)
    return markers, fps, names


def _check_first_frame(first_frame: Any) -> int:
    if isinstance(first_frame, bool) or not isinstance(first_frame, int) or first_frame < 1:
        raise ValueError(f"first_frame must be an integer >= 1, got {first_frame!r}")
    return first_frame


def export_trc(
    path: str | os.PathLike[str],
    result_or_markers: Any,
    fps: float,
    names: Sequence[str] = MARKERS,
    *,
    body: BodyModel | None = None,
    first_frame: int = 1,
    y_up: bool = False,
) -> Path:
    """Write marker trajectories as an OpenSim TRC file (mm; see the module docstring).

    ``result_or_markers``: a TrackResult or poses (T, 51) with ``body``, or markers (T, P, 3)
    mm; ``fps``: frames per second; ``names``: P marker names (default the 15 HumanEva virtual
    joints, :data:`mocap_gym.body.skeleton.MARKERS`). Returns the path.
    """
    markers, fps, names = _export_args(result_or_markers, fps, names, body, y_up)
    first_frame = _check_first_frame(first_frame)
    p = Path(path)
    t, n = markers.shape[:2]
    head = [
        f"PathFileType\t4\t(X/Y/Z)\t{p.name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
        "OrigDataStartFrame\tOrigNumFrames",
        f"{fps!r}\t{fps!r}\t{t}\t{n}\tmm\t{fps!r}\t{first_frame}\t{t}",
        "Frame#\tTime\t" + "\t".join(f"{name}\t\t" for name in names),
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, n + 1)),
        "",
    ]
    text = np.char.mod("%.6f", markers.reshape(t, 3 * n))
    text[np.isnan(markers.reshape(t, 3 * n))] = ""
    rows = [f"{first_frame + k}\t{k / fps:.6f}\t" + "\t".join(text[k]) for k in range(t)]
    p.write_text("\n".join(head + rows) + "\n", encoding="ascii")
    return p


@dataclass(frozen=True)
class TrcData:
    """A TRC file read back: ``markers`` (T, P, 3) in ``units`` (NaN where empty), ``names``,
    ``frames`` (T,) frame numbers, ``times`` (T,) seconds, ``rate`` Hz."""

    markers: np.ndarray
    names: tuple[str, ...]
    frames: np.ndarray
    times: np.ndarray
    rate: float
    units: str


def read_trc(path: str | os.PathLike[str]) -> TrcData:
    """Read a TRC file as :func:`export_trc` writes it (and OpenSim's own, tab separated).

    ValueError naming the file and line when the header is malformed, a row has the wrong
    number of columns or a value is not a number.
    """
    p = Path(path)
    lines = p.read_text(encoding="utf-8", errors="strict").splitlines()
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise ValueError(f"{p}:1: not a TRC file (expected 'PathFileType' on line 1)")
    keys, values = lines[1].split("\t"), lines[2].split("\t")
    if len(keys) != len(values):
        raise ValueError(f"{p}:3: {len(values)} header values for {len(keys)} header keys")
    meta = dict(zip(keys, values, strict=True))
    try:
        rate = real_number(float(meta["DataRate"]), f"{p}:3: DataRate", positive=True)
        n_frames, n_markers = int(meta["NumFrames"]), int(meta["NumMarkers"])
    except (KeyError, ValueError) as exc:
        raise ValueError(f"{p}:3: bad DataRate/NumFrames/NumMarkers ({exc})") from exc
    names = tuple(x for x in lines[3].split("\t")[2:] if x.strip())
    if len(names) != n_markers:
        raise ValueError(f"{p}:4: {len(names)} marker names, NumMarkers says {n_markers}")
    rows = [ln for ln in lines[5:] if ln.strip()]
    if len(rows) != n_frames:
        raise ValueError(f"{p}: {len(rows)} data rows, NumFrames says {n_frames}")
    data = np.full((n_frames, 2 + 3 * n_markers), np.nan)
    for k, row in enumerate(rows):
        cells = row.split("\t")
        cells += [""] * (2 + 3 * n_markers - len(cells))  # trailing empty cells may be cut
        if len(cells) != 2 + 3 * n_markers:
            raise ValueError(
                f"{p}: data row {k + 1} has {len(cells)} columns, expected {data.shape[1]}"
            )
        try:
            data[k] = [float(c) if c.strip() else np.nan for c in cells]
        except ValueError as exc:
            raise ValueError(f"{p}: data row {k + 1}: {exc}") from exc
    return TrcData(
        markers=data[:, 2:].reshape(n_frames, n_markers, 3),
        names=names,
        frames=data[:, 0].astype(np.int64),
        times=data[:, 1],
        rate=rate,
        units=meta.get("Units", ""),
    )


def export_c3d(
    path: str | os.PathLike[str],
    result_or_markers: Any,
    fps: float,
    names: Sequence[str] = MARKERS,
    *,
    body: BodyModel | None = None,
    first_frame: int = 1,
    y_up: bool = False,
) -> Path:
    """Write marker trajectories as a C3D file (float32, mm) through the ``c3d`` package.

    Arguments as :func:`export_trc`. Read it back with :func:`mocap_gym.datasets.formats.c3d.read_c3d`.
    """
    from mocap_gym.datasets.formats.c3d import write_c3d

    markers, fps, names = _export_args(result_or_markers, fps, names, body, y_up)
    return write_c3d(path, markers, names, fps, first_frame=_check_first_frame(first_frame))
