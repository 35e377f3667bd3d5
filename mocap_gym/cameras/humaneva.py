"""HumanEva ``.cal`` calibration files (``S*/Calibration_Data/{C1..C3,BW1..BW4}.cal``).

A ``.cal`` file is plain ASCII holding 22 numbers of Bouguet's camera model, separated by any
whitespace (spaces, tabs, line breaks; commas are tolerated too), in this order::

    fc (2)  cc (2)  alpha_c (1)  kc = k1 k2 p1 p2 k3 (5)  R (9, row-major)  T (3, mm)

World -> camera is ``Xc = R X + T``; world units are millimetres (HumanEva's mocap is in mm).
The file does not hold the image size: HumanEva-I's videos are 640x480, the default here.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from mocap_gym.cameras.camera import Camera

__all__ = ["CAL_COUNT", "format_humaneva_cal", "load_humaneva_cal", "save_humaneva_cal"]

#: Number of values in a HumanEva ``.cal`` file.
CAL_COUNT = 22


def load_humaneva_cal(
    path: str | os.PathLike[str], name: str | None = None, width: int = 640, height: int = 480
) -> Camera:
    """Read a HumanEva ``.cal`` file into a :class:`Camera`.

    ``name`` defaults to the file's stem (``BW1.cal`` -> ``"BW1"``); ``width``/``height`` are the
    image size in pixels (not stored in the file). Raises ValueError naming the file when it
    does not hold exactly 22 numbers, a value is not a number, or the camera is invalid.
    """
    p = Path(path)
    tokens = [t for t in re.split(r"[\s,;]+", p.read_text(encoding="ascii", errors="replace")) if t]
    if len(tokens) != CAL_COUNT:
        raise ValueError(
            f"{p}: a HumanEva .cal file holds {CAL_COUNT} numbers (fc 2, cc 2, alpha_c 1, kc 5, "
            f"R 9, T 3), got {len(tokens)}"
        )
    try:
        v = np.array([float(t) for t in tokens])
    except ValueError as exc:
        raise ValueError(f"{p}: every entry of a .cal file must be a number ({exc})") from exc
    cam_name = name if name is not None else p.stem
    try:
        return Camera(
            name=cam_name, width=width, height=height, fc=v[0:2], cc=v[2:4], alpha_c=v[4],
            kc=v[5:10], R=v[10:19].reshape(3, 3), T=v[19:22],
        )  # fmt: skip
    except ValueError as exc:
        raise ValueError(f"{p}: {exc}") from exc


def format_humaneva_cal(camera: Camera) -> str:
    """The ``.cal`` text of ``camera``: one number per line, round-trip exact."""
    values = np.concatenate(
        [camera.fc, camera.cc, [camera.alpha_c], camera.kc, camera.R.ravel(), camera.T]
    )
    return "".join(f"{float(x)!r}\n" for x in values)


def save_humaneva_cal(camera: Camera, path: str | os.PathLike[str]) -> None:
    """Write ``camera`` as a HumanEva ``.cal`` file (the image size is not stored)."""
    Path(path).write_text(format_humaneva_cal(camera), encoding="ascii")
