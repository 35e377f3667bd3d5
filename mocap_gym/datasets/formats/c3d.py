"""C3D point data, read and written through the ``c3d`` package (https://www.c3d.org).

:func:`read_c3d` returns the 3D points of a file as :class:`C3DData`; :func:`write_c3d` writes
point trajectories. Both are thin layers over the ``c3d`` PyPI package (pure Python, reads and
writes the Intel, DEC and MIPS processor types, integer and float point data); this module adds
what the HumanEva loader and the exporters need on top of it:

* Units: coordinates are converted to millimetres from ``POINT:UNITS`` (``mm``, ``cm``, ``m``);
  other units raise. Files are written in mm, float32 (``POINT:SCALE = -1``).
* Invalid points: a point whose fourth word is negative is invalid (C3D convention). Many
  writers (Vicon among them) also write invalid points as all-zero coordinates;
  ``zero_is_invalid=True`` (default) treats those as invalid too. Invalid points come back as
  NaN, with residual -1. NaN points are written invalid.
* Labels: ``POINT:LABELS`` then ``LABELS2``, ``LABELS3``... (files with more than 255 points),
  stripped; a ``"Subject:"`` prefix is kept. Missing labels are named ``point{i}``.
* Errors: a file that is not C3D, or is truncated (fewer frames than its header announces), raises
  ``ValueError`` naming the file.

Not read: analog data, events.
"""

from __future__ import annotations

import io
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mocap_gym._values import real_array, real_number

__all__ = ["C3DData", "read_c3d", "write_c3d"]

_UNITS_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
#: Longest point label written (C3D labels are fixed-width strings; 32 is a common limit).
MAX_LABEL = 32


@dataclass(frozen=True)
class C3DData:
    """Points of a C3D file.

    ``points`` (T, P, 3) float64 mm, NaN where invalid; ``residuals`` (T, P) float64 (-1 where
    invalid); ``labels`` P strings (stripped; a ``"Subject:"`` prefix is kept); ``rate`` Hz;
    ``first_frame`` the file's 1-based number of the first frame; ``parameters`` every parameter
    as ``{"GROUP:NAME": value}`` (strings, lists of strings, or numpy arrays in C3D's Fortran
    dimension order reversed, as the raw bytes lie).
    """

    points: np.ndarray
    residuals: np.ndarray
    labels: tuple[str, ...]
    rate: float
    first_frame: int
    parameters: dict[str, Any] = field(repr=False)


def _param_value(param: Any) -> Any:
    """A parameter's value: str / list of str for character data, else a numpy array
    (1-D for a scalar or a vector, C3D's dimensions reversed for more)."""
    dims = list(param.dimensions)
    if param.bytes_per_element == -1:
        if len(dims) <= 1:
            return param.string_value.strip()
        return [str(s).strip() for s in np.ravel(param.string_array).tolist()]
    if 0 in dims:
        return np.zeros(0)
    if param.bytes_per_element == 4:
        arr = param.float_array if dims else np.array([param.float_value])
    elif param.bytes_per_element in (1, 2):
        scalar = param.int8_value if param.bytes_per_element == 1 else param.int16_value
        arr = param.int_array if dims else np.array([scalar])
    else:
        return param.bytes
    arr = np.array(arr)
    return arr.reshape(dims[::-1]) if len(dims) > 1 else arr.ravel()


def _labels(params: dict[str, Any], n_points: int) -> tuple[str, ...]:
    labels: list[str] = []
    for key in ["POINT:LABELS"] + [f"POINT:LABELS{i}" for i in range(2, 10)]:
        v = params.get(key)
        if v is None:
            continue
        labels.extend([v] if isinstance(v, str) else v)
    labels = labels[:n_points] + [f"point{i}" for i in range(len(labels), n_points)]
    return tuple(labels)


def read_c3d(path: str | os.PathLike[str], *, zero_is_invalid: bool = True) -> C3DData:
    """Read the 3D points of a C3D file; see the module docstring. Raises ValueError naming the
    file when it is truncated, not C3D, or in unknown units."""
    import c3d

    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"{p}: cannot read ({exc})") from exc
    if len(data) < 512 or data[1] != 0x50:
        raise ValueError(f"{p}: not a readable C3D file (no 0x50 key in the header's second byte)")
    with warnings.catch_warnings():
        # The library warns about optional parameters a file lacks and stops at a truncated
        # frame with a warning; truncation is an error below, the rest is not news.
        warnings.simplefilter("ignore")
        try:
            reader = c3d.Reader(io.BytesIO(data))
            params = {
                f"{gname}:{pname}": _param_value(prm)
                for gname, group in reader.group_items()
                for pname, prm in group.param_items()
            }
            n_points = int(reader.point_used)
            n_frames = int(reader.frame_count)
            frames = [pts for _, pts, _ in reader.read_frames(copy=True)]
        except Exception as exc:  # the library raises assorted errors on damaged files
            raise ValueError(f"{p}: not a readable C3D file ({type(exc).__name__}: {exc})") from exc
    if len(frames) < n_frames:
        raise ValueError(
            f"{p}: not a readable C3D file (truncated: the header announces {n_frames} frames of "
            f"{n_points} points, the file holds {len(frames)})"
        )
    units = params.get("POINT:UNITS", "mm")
    units = units.strip().lower() if isinstance(units, str) and units.strip() else "mm"
    if units not in _UNITS_MM:
        raise ValueError(f"{p}: POINT:UNITS {units!r} is not one of {sorted(_UNITS_MM)}")
    arr = np.stack(frames).astype(np.float64) if frames else np.zeros((0, n_points, 5))
    xyz = arr[..., :3]
    invalid = arr[..., 3] < 0
    if zero_is_invalid:
        invalid |= np.all(xyz == 0, axis=-1)
    points = np.where(invalid[..., None], np.nan, xyz * _UNITS_MM[units])
    residuals = np.where(invalid, -1.0, arr[..., 3])
    return C3DData(
        points=points,
        residuals=residuals,
        labels=_labels(params, n_points),
        rate=float(reader.point_rate),
        first_frame=int(reader.first_frame),
        parameters=params,
    )


def write_c3d(
    path: str | os.PathLike[str],
    points: np.ndarray,
    labels: Sequence[str],
    rate: float,
    *,
    first_frame: int = 1,
) -> Path:
    """Write point trajectories ``points`` (T, P, 3) mm (NaN = invalid) as a C3D file.

    ``labels``: P distinct, non-empty ASCII names of at most :data:`MAX_LABEL` characters;
    ``rate``: frames per second (> 0); ``first_frame``: the 1-based number of the first frame.
    Float32 data in mm (``POINT:UNITS = "mm"``); valid points get residual 0 and no camera bits,
    invalid ones the C3D invalid mark. Returns the path.
    """
    import c3d

    pts = real_array(points, "write_c3d: points (mm)", (None, None, 3), allow_nan=True)
    t, n, _ = pts.shape
    if t == 0 or n == 0:
        raise ValueError(
            f"write_c3d: needs at least one frame and one point, got shape {pts.shape}"
        )
    rate = real_number(rate, "write_c3d: rate (Hz)", positive=True)
    names = list(labels)
    if len(names) != n:
        raise ValueError(f"write_c3d: {n} points need {n} labels, got {len(names)}")
    for name in names:
        if not isinstance(name, str) or not name.strip() or not name.isascii():
            raise ValueError(f"write_c3d: labels must be non-empty ASCII strings, got {name!r}")
        if len(name) > MAX_LABEL:
            raise ValueError(f"write_c3d: label {name!r} is longer than {MAX_LABEL} characters")
    if len(set(names)) != len(names):
        raise ValueError(f"write_c3d: labels must be distinct, got {names}")
    if isinstance(first_frame, bool) or not isinstance(first_frame, int) or first_frame < 1:
        raise ValueError(f"write_c3d: first_frame must be an integer >= 1, got {first_frame!r}")
    if np.nanmax(np.abs(pts), initial=0.0) > 1e30:
        raise ValueError("write_c3d: coordinates exceed float32 range")
    writer = c3d.Writer(point_rate=rate, point_scale=-1.0, point_units="mm  ")
    frames = []
    for k in range(t):
        rec = np.zeros((n, 5), dtype=np.float64)
        bad = np.isnan(pts[k]).any(axis=1)
        rec[:, :3] = np.where(bad[:, None], 0.0, pts[k])
        rec[bad, 3] = -1.0  # the C3D invalid mark
        frames.append((rec, np.zeros((0, 0))))
    writer.add_frames(frames)
    writer.set_point_labels(names)
    writer.set_start_frame(first_frame)
    p = Path(path)
    with open(p, "wb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "No analog data found": none is written, on purpose
        writer.write(handle)
    return p
