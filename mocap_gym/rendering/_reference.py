"""Slow reference paths for the fast backend: an exact rasteriser and an OpenCV baseline.

* :func:`exact_part_masks`: the tracking model's full per-part hulls projected with the rig
  (float64, numpy), each part's 2D convex hull tested against every pixel centre in its bounding
  box (centre inside or on the boundary); parts with a vertex at depth ``<= near`` dropped, as the
  fast backend does. A Python loop over candidates, cameras and parts: for tests only.
* :class:`Cv2HullRenderer`: the "simple numpy/OpenCV" baseline of the benchmark: numpy FK and
  posing, one batched projection, then per candidate, camera and part ``cv2.convexHull`` and
  ``cv2.fillConvexPoly`` (``shift=4`` sub-pixel vertices, outline moved half a pixel inwards,
  since OpenCV's fill is inclusive). Not registered as a backend.
"""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from mocap_gym.body.mesh import BodyModel
from mocap_gym.body.skeleton import check_full_poses
from mocap_gym.rendering.base import SilhouetteRenderer


def _posed_points(body: BodyModel, poses: np.ndarray) -> np.ndarray:
    """(N, P, 3) world hull points of every part, concatenated in part order."""
    return np.concatenate(body.posed_parts(poses), axis=1)


def _part_slices(body: BodyModel) -> list[slice]:
    sizes = [len(p) for p in body.parts_model.points]
    ends = np.cumsum(sizes)
    return [slice(int(e - s), int(e)) for s, e in zip(sizes, ends, strict=True)]


def exact_part_masks(
    rig, body: BodyModel, full_poses: np.ndarray, near: float = 10.0
) -> np.ndarray:
    """(N, V, H, W) bool: exact centre-sampled silhouettes of the full part hulls (test reference)."""
    poses = check_full_poses(full_poses)
    width, height = int(rig.sizes[0, 0]), int(rig.sizes[0, 1])
    uv, depth = rig.project_with_depth(_posed_points(body, poses), method="numpy")
    out = np.zeros((len(poses), len(rig), height, width), dtype=bool)
    for n in range(len(poses)):
        for v in range(len(rig)):
            for sl in _part_slices(body):
                if np.any(depth[n, v, sl] <= near):
                    continue
                q = uv[n, v, sl]
                try:
                    hull = q[ConvexHull(q).vertices]  # counter-clockwise (x right, y down)
                except QhullError:
                    continue
                x0 = max(int(np.ceil(hull[:, 0].min())), 0)
                x1 = min(int(np.floor(hull[:, 0].max())), width - 1)
                y0 = max(int(np.ceil(hull[:, 1].min())), 0)
                y1 = min(int(np.floor(hull[:, 1].max())), height - 1)
                if x0 > x1 or y0 > y1:
                    continue
                ys, xs = np.mgrid[y0 : y1 + 1, x0 : x1 + 1]
                a, b = hull, np.roll(hull, -1, axis=0)
                cross = (b[:, 0, None, None] - a[:, 0, None, None]) * (
                    ys[None] - a[:, 1, None, None]
                ) - (b[:, 1, None, None] - a[:, 1, None, None]) * (xs[None] - a[:, 0, None, None])
                out[n, v, y0 : y1 + 1, x0 : x1 + 1] |= np.all(cross >= 0, axis=0)
    return out


def _shrink(poly: np.ndarray, d: float) -> np.ndarray:
    """Move the edges of a convex polygon (K, 2) inwards by ``d`` (mitred vertices)."""
    e = np.roll(poly, -1, axis=0) - poly
    length = np.linalg.norm(e, axis=1, keepdims=True)
    keep = length[:, 0] > 1e-9
    poly, e, length = poly[keep], e[keep], length[keep]
    if len(poly) < 3:
        return poly
    n = np.stack([-e[:, 1], e[:, 0]], axis=1) / length  # left normal
    area2 = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    if area2 < 0:  # make n point inwards
        n = -n
    n_prev = np.roll(n, 1, axis=0)
    denom = np.maximum(1.0 + np.sum(n * n_prev, axis=1, keepdims=True), 0.2)
    return poly + d * (n + n_prev) / denom


class Cv2HullRenderer(SilhouetteRenderer):
    """Baseline: per-part ``cv2.convexHull`` + ``cv2.fillConvexPoly`` (see the module docstring)."""

    name: ClassVar[str] = "cv2"
    GEOMETRIES: ClassVar[tuple[str, ...]] = ("parts",)

    def __init__(self, rig, body: BodyModel, geometry: str = "parts", near: float = 10.0) -> None:
        super().__init__(rig, body, geometry)
        self.near = near
        self._slices = _part_slices(body)

    def render(self, full_poses: np.ndarray) -> np.ndarray:
        poses = check_full_poses(full_poses)
        v_n, height, width = self.image_shape
        uv, depth = self.rig.project_with_depth(
            _posed_points(self.body, poses), dtype=np.float32, method="numpy"
        )
        out = np.zeros((len(poses), v_n, height, width), dtype=np.uint8)
        scale = 16.0  # shift=4
        for n in range(len(poses)):
            for v in range(v_n):
                img = out[n, v]
                for sl in self._slices:
                    if np.any(depth[n, v, sl] <= self.near):
                        continue
                    hull = cv2.convexHull(uv[n, v, sl])[:, 0, :].astype(np.float64)
                    hull = _shrink(hull, 0.5)
                    if len(hull) < 3:
                        continue
                    pts = np.round(np.clip(hull, -1e5, 1e5) * scale).astype(np.int32)
                    cv2.fillConvexPoly(img, pts, 1, lineType=cv2.LINE_8, shift=4)
        return out.view(bool)
