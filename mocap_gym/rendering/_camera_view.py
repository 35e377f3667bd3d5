"""One calibrated camera as the pyrender backend draws it (:mod:`mocap_gym.rendering.pyrender_backend`).

* :class:`CameraView`: the camera's pinhole node on the shared canvas, how the canvas becomes the
  image (centre samples at ``supersample=s``, area averages for colour, or the ``cv2.remap`` of
  the image warp), and the pre-distortion of vertices (``distortion="geometry"``);
* :func:`distortion_radius`: the normalised radius just outside the image up to which the
  camera's lens model is one-to-one (beyond it vertices are extended radially).

The method and its measurements: the backend's module docstring and docs/rendering.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from mocap_gym.cameras.camera import Camera, distort_project

__all__ = ["CameraView", "distortion_radius"]


@dataclass
class CameraView:
    """One camera as drawn: a pinhole on the shared canvas, and how to map it to the image."""

    camera: Camera
    node: Any  # pyrender camera node
    # distortion="warp": cv2.remap maps in fixed point (CV_16SC2 + CV_16UC1), nearest neighbour;
    # None where the canvas is the image itself (at scale s: see to_image).
    map1: np.ndarray | None
    map2: np.ndarray | None
    scale: int = 1
    # distortion="geometry" on a camera with kc != 0: vertices are pre-distorted, exactly up to
    # the normalised radius r_lim (just outside the image), radially extended beyond it.
    predistort: bool = False
    r_lim: float = math.inf

    def to_image(self, canvas: np.ndarray, area: bool = False) -> np.ndarray:
        """Canvas (Hc, Wc[, C]) → image (H, W[, C]), same dtype.

        ``area``: average each pixel's s x s block (colour) rather than take its centre sample.
        """
        H, W, s = self.camera.height, self.camera.width, self.scale
        if self.map1 is not None:
            return cv2.remap(
                canvas, self.map1, self.map2, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT
            )
        if s == 1:
            return canvas[:H, :W]
        if area:
            return cv2.resize(canvas[: H * s, : W * s], (W, H), interpolation=cv2.INTER_AREA)
        return np.ascontiguousarray(canvas[s // 2 : H * s : s, s // 2 : W * s : s])

    def predistorted(self, points: np.ndarray, znear: float) -> tuple[np.ndarray, np.ndarray]:
        """World points (M, 3) mm → where to draw them (M, 3) world mm, and their pixels (M, 2).

        A point at camera coordinates ``(x, y, z)``, ``z > znear``, is moved to ``(xd·z, yd·z, z)``
        with ``(xd, yd)`` the distorted ``(x/z, y/z)``: the pinhole projection of the result is
        the camera model's projection of the point. Points at ``z <= znear`` stay where they are
        (GL clips them); their pixels are ``nan``.
        """
        c = self.camera
        xc = points @ c.R.T + c.T
        z = xc[:, 2]
        front = z > znear
        zs = np.where(front, z, 1.0)
        x, y = xc[:, 0] / zs, xc[:, 1] / zs
        r = np.hypot(x, y)
        with np.errstate(divide="ignore"):
            shrink = np.where(r > self.r_lim, self.r_lim / r, 1.0)
        xd, yd = distort_project(
            x * shrink, y * shrink, np.ones_like(x), np.ones(2), np.zeros(2), np.asarray(0.0), c.kc
        )
        xd, yd = xd / shrink, yd / shrink
        moved = np.where(front[:, None], np.stack([xd * zs, yd * zs, z], axis=1), xc)
        u = c.fc[0] * (xd + c.alpha_c * yd) + c.cc[0]
        v = c.fc[1] * yd + c.cc[1]
        uv = np.where(front[:, None], np.stack([u, v], axis=1), np.nan)
        return (moved - c.T) @ c.R, uv


def distortion_radius(cam: Camera, uv: tuple[np.ndarray, np.ndarray]) -> float:
    """A normalised radius just outside the image up to which the lens model is one-to-one.

    ``uv``: the pinhole coordinates of the image's pixel centres (:func:`~mocap_gym.rendering.gl_camera.pinhole_coords`). The
    circle of that radius must map outside the image (pixel centres), and the radial factor
    ``r·(1 + k1 r² + k2 r⁴ + k3 r⁶)`` must increase up to it.
    """
    u, v = uv
    y = (v - cam.cc[1]) / cam.fc[1]
    x = (u - cam.cc[0]) / cam.fc[0] - cam.alpha_c * y
    r_img = float(np.hypot(x, y).max())
    k1, k2, _, _, k3 = cam.kc
    theta = np.linspace(0.0, 2.0 * np.pi, 1441)
    for factor in (1.25, 1.1, 1.02):
        r = r_img * factor
        rr = np.linspace(0.0, r, 2001) ** 2
        if (1.0 + rr * (3.0 * k1 + rr * (5.0 * k2 + rr * 7.0 * k3))).min() <= 0.0:
            continue
        ud, vd = distort_project(
            r * np.cos(theta), r * np.sin(theta), np.ones_like(theta), cam.fc, cam.cc,
            np.asarray(cam.alpha_c), cam.kc,
        )  # fmt: skip
        eps = 1e-3
        out = (ud < -eps) | (ud > cam.width - 1 + eps) | (vd < -eps) | (vd > cam.height - 1 + eps)
        if out.all():
            return r
    raise ValueError(
        f"camera {cam.name!r}: the lens distortion kc={cam.kc.tolist()} folds over just outside "
        f"the image (normalised radius {r_img:.3g}); the model is not a real lens's"
    )
