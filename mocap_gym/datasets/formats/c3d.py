"""A minimal C3D reader (3D point data only), pure numpy. Specification: https://www.c3d.org.

What is read: the header (first 512-byte block), the parameter section (groups and parameters;
``POINT:LABELS`` (+ ``LABELS2``...), ``POINT:SCALE``, ``POINT:RATE``, ``POINT:DATA_START``,
``POINT:USED``, ``POINT:FRAMES``, ``POINT:UNITS``, ``ANALOG`` sizes to skip analog samples) and
the point data, integer (int16 scaled by ``POINT:SCALE``) or float (``POINT:SCALE < 0``), for the
Intel (little-endian), DEC (VAX floats) and MIPS (big-endian) processor types.

A point's fourth word holds the residual (low byte, times ``|scale|``) and the camera mask; a
negative fourth word marks the point invalid (C3D convention). Many writers (Vicon among them)
also write invalid points as all-zero coordinates; ``zero_is_invalid=True`` (default) treats
those as invalid too. Invalid points come back as NaN. Coordinates are converted to millimetres
from ``POINT:UNITS`` (``mm``, ``cm``, ``m``); other units raise.

Not read: analog data, events, the rotation section. The ``c3d`` PyPI package is more complete;
this reader avoids a dependency for the one thing the HumanEva loader needs.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["C3DData", "read_c3d"]

_BLOCK = 512
_INTEL, _DEC, _MIPS = 84, 85, 86
_UNITS_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


@dataclass(frozen=True)
class C3DData:
    """Points of a C3D file.

    ``points`` (T, P, 3) float64 mm, NaN where invalid; ``residuals`` (T, P) float64 (-1 where
    invalid); ``labels`` P strings (stripped; a ``"Subject:"`` prefix is kept); ``rate`` Hz;
    ``first_frame`` the file's 1-based number of the first frame; ``parameters`` every parameter
    as ``{"GROUP:NAME": value}`` (strings, or numpy arrays in C3D's Fortran dimension order).
    """

    points: np.ndarray
    residuals: np.ndarray
    labels: tuple[str, ...]
    rate: float
    first_frame: int
    parameters: dict[str, Any] = field(repr=False)


def _i8(byte: int) -> int:
    """A byte as a signed int8."""
    return byte - 256 if byte > 127 else byte


def _dec_to_ieee(raw: bytes, count: int) -> np.ndarray:
    """DEC (VAX F) floats -> float32: swap the 16-bit halves, read as IEEE, divide by 4."""
    b = np.frombuffer(raw, dtype=np.uint8, count=4 * count).reshape(-1, 4)
    swapped = b[:, [2, 3, 0, 1]].copy().view("<f4").ravel()
    return swapped / np.float32(4.0)


class _Reader:
    def __init__(self, data: bytes, path: Path) -> None:
        self.data, self.path = data, path
        self.proc = _INTEL

    def fail(self, msg: str) -> ValueError:
        return ValueError(f"{self.path}: not a readable C3D file ({msg})")

    def ints(self, off: int, count: int, dtype: str) -> np.ndarray:
        size = np.dtype(dtype).itemsize * count
        if off < 0 or off + size > len(self.data):
            raise self.fail(f"truncated at byte {off} (file has {len(self.data)} bytes)")
        endian = ">" if self.proc == _MIPS else "<"
        return np.frombuffer(self.data, dtype=endian + dtype, count=count, offset=off)

    def floats(self, off: int, count: int) -> np.ndarray:
        if off < 0 or off + 4 * count > len(self.data):
            raise self.fail(f"truncated at byte {off} (file has {len(self.data)} bytes)")
        if self.proc == _DEC:
            return _dec_to_ieee(self.data[off : off + 4 * count], count)
        endian = ">" if self.proc == _MIPS else "<"
        return np.frombuffer(self.data, dtype=endian + "f4", count=count, offset=off)


def _parse_parameters(r: _Reader, start_block: int) -> dict[str, Any]:
    base = (start_block - 1) * _BLOCK
    if base + 4 > len(r.data):
        raise r.fail(f"parameter block {start_block} lies past the end of the file")
    if r.data[base + 1] != 0x50:
        raise r.fail(f"parameter section has no 0x50 key at byte {base + 1}")
    r.proc = r.data[base + 3]
    if r.proc not in (_INTEL, _DEC, _MIPS):
        raise r.fail(f"unknown processor type {r.proc} (expected 84, 85 or 86)")
    n_blocks = r.data[base + 2]
    end = min(len(r.data), base + max(1, n_blocks) * _BLOCK)
    groups: dict[int, str] = {}
    raw_params: list[tuple[int, str, Any]] = []
    off = base + 4
    while off + 2 <= end:
        n_chars = abs(_i8(r.data[off]))
        gid = int(_i8(r.data[off + 1]))
        if n_chars == 0:
            break
        name = r.data[off + 2 : off + 2 + n_chars].decode("ascii", "replace").strip().upper()
        p = off + 2 + n_chars
        nxt = int(r.ints(p, 1, "i2")[0])
        body = p + 2
        if gid < 0:
            groups[-gid] = name
        else:
            dtype = int(_i8(r.data[body]))
            ndim = r.data[body + 1]
            dims = list(r.data[body + 2 : body + 2 + ndim])
            q = body + 2 + ndim
            count = int(np.prod(dims)) if ndim else 1
            if dtype == -1:
                raw = r.data[q : q + count].decode("latin-1")
                if ndim <= 1:
                    value: Any = raw.strip()
                else:
                    width = dims[0]
                    value = [raw[i : i + width].strip() for i in range(0, count, width)]
            elif dtype == 1:
                value = np.frombuffer(r.data, np.uint8, count, q).copy()
            elif dtype == 2:
                value = r.ints(q, count, "i2").copy()
            elif dtype == 4:
                value = r.floats(q, count).copy()
            else:
                raise r.fail(f"parameter {name!r} has unknown data type {dtype}")
            if not isinstance(value, str | list) and ndim > 1:
                value = value.reshape(dims[::-1])
            raw_params.append((gid, name, value))
        if nxt == 0:
            break
        off = p + nxt
    return {f"{groups.get(g, str(g))}:{n}": v for g, n, v in raw_params}


def _scalar(params: dict, key: str, default: float) -> float:
    v = params.get(key)
    if v is None or isinstance(v, str | list) or np.size(v) == 0:
        return default
    return float(np.ravel(v)[0])


def read_c3d(path: str | os.PathLike[str], *, zero_is_invalid: bool = True) -> C3DData:
    """Read the 3D points of a C3D file; see the module docstring. Raises ValueError naming the
    file when it is truncated or not C3D."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"{p}: cannot read ({exc})") from exc
    r = _Reader(data, p)
    if len(data) < _BLOCK or data[1] != 0x50:
        raise r.fail("no 0x50 key in the header's second byte")
    params = _parse_parameters(r, data[0])
    head = r.ints(0, 12, "u2")
    n_points = int(head[1])
    n_analog_per_frame = int(head[2])
    first, last = int(head[3]), int(head[4])
    scale = float(r.floats(12, 1)[0])
    data_start = int(head[8])
    rate = float(r.floats(20, 1)[0])
    n_points = int(_scalar(params, "POINT:USED", n_points)) & 0xFFFF
    scale = _scalar(params, "POINT:SCALE", scale)
    rate = _scalar(params, "POINT:RATE", rate)
    data_start = int(_scalar(params, "POINT:DATA_START", data_start)) & 0xFFFF
    n_frames = last - first + 1
    if "POINT:FRAMES" in params:
        pf = int(_scalar(params, "POINT:FRAMES", n_frames))
        pf = pf & 0xFFFF if pf < 0 else pf  # stored as int16; unsigned when > 32767
        if pf > n_frames:
            n_frames = pf
    if n_frames < 0:
        raise r.fail(f"last frame {last} precedes first frame {first}")
    labels: list[str] = []
    for key in ["POINT:LABELS"] + [f"POINT:LABELS{i}" for i in range(2, 10)]:
        v = params.get(key)
        if v is None:
            continue
        labels.extend([v] if isinstance(v, str) else v)
    labels = labels[:n_points] + [f"point{i}" for i in range(len(labels), n_points)]
    units = params.get("POINT:UNITS", "mm")
    units = units if isinstance(units, str) else "mm"
    if units.strip().lower() not in _UNITS_MM:
        raise r.fail(f"POINT:UNITS {units!r} is not one of {sorted(_UNITS_MM)}")
    to_mm = _UNITS_MM[units.strip().lower()]
    is_float = scale < 0
    word = 4 if is_float else 2
    frame_words = 4 * n_points + n_analog_per_frame
    off = (data_start - 1) * _BLOCK
    need = off + n_frames * frame_words * word
    if data_start < 2 or need > len(data):
        raise r.fail(
            f"point data of {n_frames} frames x {n_points} points needs {need} bytes from block "
            f"{data_start}, file has {len(data)} (truncated?)"
        )
    if is_float:
        flat = r.floats(off, n_frames * frame_words).astype(np.float64)
    else:
        flat = r.ints(off, n_frames * frame_words, "i2").astype(np.float64)
    frames = flat.reshape(n_frames, frame_words)[:, : 4 * n_points].reshape(n_frames, n_points, 4)
    xyz = frames[..., :3] * (1.0 if is_float else scale)
    fourth = frames[..., 3]
    fourth_i = np.round(fourth).astype(np.int64)
    invalid = fourth_i < 0
    if zero_is_invalid:
        invalid |= np.all(xyz == 0, axis=-1)
    residual = np.where(invalid, -1.0, (fourth_i & 0xFF) * abs(scale))
    points = np.where(invalid[..., None], np.nan, xyz * to_mm)
    return C3DData(
        points=points,
        residuals=residual,
        labels=tuple(labels),
        rate=rate,
        first_frame=first,
        parameters=params,
    )
