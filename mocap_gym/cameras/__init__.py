"""Calibrated cameras: Bouguet's pinhole model with distortion, rigs, and calibration files.

* :class:`Camera` (``camera.py``): one camera, ``Xc = R X + T`` (world mm, Z up), Bouguet's
  ``project_points2`` model (``kc = [k1, k2, p1, p2, k3]``, skew ``alpha_c``); OpenCV import and
  export (:meth:`Camera.from_opencv`, :meth:`Camera.to_opencv`), :func:`look_at`.
* :class:`CameraRig` (``rig.py``): V cameras, projection of (N, P, 3) points into
  (N, V, P, 2) pixels in one matrix product; the JSON rig file format (see ``rig.py``, FORMAT).
* :func:`load_humaneva_cal` (``humaneva.py``): HumanEva ``.cal`` files.
* :func:`load_pose2sim_calib`, :func:`load_easymocap` and their writers (``mocap_formats.py``):
  Pose2Sim ``Calib.toml`` and EasyMocap ``intri.yml``/``extri.yml`` (metres) as rigs in mm.
* :func:`default_rig` (``default.py``): the shipped HumanEva-like 4-camera rig, BW1..BW4.

Pixel convention (as OpenCV and Bouguet): 0-based, pixel centres at integer coordinates;
``(0, 0)`` is the centre of the top-left pixel, the image spans ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``.
"""

from typing import TYPE_CHECKING, Any

from mocap_gym.cameras.camera import Camera, look_at
from mocap_gym.cameras.humaneva import load_humaneva_cal, save_humaneva_cal
from mocap_gym.cameras.mocap_formats import (
    load_easymocap,
    load_pose2sim_calib,
    save_easymocap,
    save_pose2sim_calib,
)
from mocap_gym.cameras.rig import CameraRig

from_opencv = Camera.from_opencv

if TYPE_CHECKING:
    from mocap_gym.cameras.default import default_rig, make_default_rig


def __getattr__(name: str) -> Any:
    # Lazy, so that ``python -m mocap_gym.cameras.default`` does not import its module twice.
    if name in ("default_rig", "make_default_rig"):
        from mocap_gym.cameras import default

        return getattr(default, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Camera",
    "CameraRig",
    "default_rig",
    "from_opencv",
    "load_easymocap",
    "load_humaneva_cal",
    "load_pose2sim_calib",
    "look_at",
    "make_default_rig",
    "save_easymocap",
    "save_humaneva_cal",
    "save_pose2sim_calib",
]
