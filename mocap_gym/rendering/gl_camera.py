"""How a calibrated (OpenCV/Bouguet) camera becomes a pyrender/OpenGL camera: shared helpers.

Used by the pyrender silhouette backend (:mod:`mocap_gym.rendering.pyrender_backend`) and the
scene renderer of the recordings (:mod:`mocap_gym.rendering.scene_gl`); docs/rendering.md
explains each step:

* :data:`CV_TO_GL`: OpenCV camera axes (x right, y down, z forward) to OpenGL's (x right, y up,
  z back); a camera's pyrender pose is ``[Rᵀ · CV_TO_GL | -Rᵀ T]``;
* :func:`skew_camera_class`: pyrender's ``IntrinsicsCamera`` plus Bouguet's skew ``alpha_c``;
* :func:`look_along`: the pose of a light shining along a direction;
* :func:`pinhole_coords`: per image pixel, where its ray meets the undistorted pinhole image
  (for the image warp), with a check that the distortion inverts over the image.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from mocap_gym.cameras.camera import Camera, distort_project
from mocap_gym.rendering.gl import import_pyrender

__all__ = [
    "CV_TO_GL",
    "MAX_UNDISTORT_ERROR",
    "look_along",
    "pinhole_coords",
    "skew_camera_class",
]

#: OpenCV camera axes (x right, y down, z forward) → OpenGL camera axes (x right, y up, z back).
CV_TO_GL = np.diag([1.0, -1.0, -1.0])
CV_TO_GL.setflags(write=False)
#: Largest re-projection error (px) accepted when inverting a camera's distortion.
MAX_UNDISTORT_ERROR = 1e-3


@cache
def skew_camera_class() -> type:
    """pyrender ``IntrinsicsCamera`` plus Bouguet's skew (defined once pyrender is imported)."""
    pyrender = import_pyrender()

    class _SkewIntrinsicsCamera(pyrender.IntrinsicsCamera):
        """``IntrinsicsCamera`` whose projection also applies ``u += fx * alpha_c * y``."""

        def __init__(self, fx, fy, cx, cy, alpha_c, znear, zfar):
            super().__init__(fx=fx, fy=fy, cx=cx, cy=cy, znear=znear, zfar=zfar)
            self.alpha_c = float(alpha_c)

        def get_projection_matrix(self, width=None, height=None):
            P = super().get_projection_matrix(width, height)
            # y_gl = -y_cv, so fx*alpha_c*y_cv/z enters the x row as -2*fx*alpha_c/width * y_gl.
            P[0][1] = -2.0 * self.fx * self.alpha_c / float(width)
            return P

    return _SkewIntrinsicsCamera


def look_along(direction: np.ndarray) -> np.ndarray:
    """A (4, 4) pose whose -z axis is ``direction`` (pyrender lights shine along their -z)."""
    d = np.asarray(direction, dtype=np.float64)
    z = -d / np.linalg.norm(d)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = x, y, z
    return pose


def pinhole_coords(cam: Camera) -> tuple[np.ndarray, np.ndarray] | None:
    """Per image pixel centre, where its ray meets the undistorted pinhole image (px).

    Returns ``(u, v)`` (H, W) float64 in the camera's own pinhole pixel frame (same ``fc``,
    ``cc``, ``alpha_c``, no distortion), or ``None`` when the camera has no distortion.
    """
    if not np.any(cam.kc):
        return None
    jj, ii = np.meshgrid(np.arange(cam.width, dtype=np.float64), np.arange(cam.height))
    uv = np.stack([jj, ii], axis=-1)
    xy = cam.normalized_from_pixels(uv, iterations=50)
    x, y = xy[..., 0], xy[..., 1]
    # Check the inversion by projecting forward through the distortion.
    ud, vd = distort_project(x, y, np.ones_like(x), cam.fc, cam.cc, np.asarray(cam.alpha_c), cam.kc)
    err = np.hypot(ud - jj, vd - ii)
    if not np.all(np.isfinite(err)) or err.max() > MAX_UNDISTORT_ERROR:
        bad = ~(err <= MAX_UNDISTORT_ERROR)
        raise ValueError(
            f"camera {cam.name!r}: the lens distortion kc={cam.kc.tolist()} cannot be inverted over "
            f"the image ({int(bad.sum())} of {bad.size} pixels re-project more than "
            f"{MAX_UNDISTORT_ERROR} px off, worst {np.nanmax(err):.3g} px); the model folds over "
            f"inside the image, so the calibration is not a real lens's"
        )
    u = cam.fc[0] * (x + cam.alpha_c * y) + cam.cc[0]
    v = cam.fc[1] * y + cam.cc[1]
    return u, v
