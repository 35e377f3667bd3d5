"""Per-part convex geometry of the tracking model, prepared once for the fast rasteriser.

The tracking model (:attr:`mocap_gym.body.mesh.BodyModel.parts_model`) is 16 rigid convex
hulls. The fast backend needs, per part, in the part's rest coordinates (mm):

* the hull vertices (optionally decimated, below);
* its triangles as outward planes ``n · x <= d`` (a face is *front-facing* from a point ``c``
  when ``n · c > d``);
* its edges with their two adjacent faces: the *contour* of the hull seen from a camera centre
  is the set of edges between a front- and a back-facing face, and the projected silhouette of
  the convex part is the convex polygon those edges outline. Rasterising only contour edges
  (row extents as min/max of the crossings) needs no 2D hull and no sorting;
* a bounding sphere (centre, radius) for a cheap near-plane test.

Decimation (``tolerance_mm > 0``): a subset of the hull vertices whose hull is an *inner*
approximation with support-function error at most ``tolerance_mm`` over a dense set of
directions (greedy: start from the axis extremes, repeatedly add the vertex extreme in the
direction of largest error). The silhouette of the subset hull is then inside the full
silhouette and within about ``tolerance_mm`` of it in every view. ``tolerance_mm = 0`` keeps
every hull vertex (exact).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull


def fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * i / n)
    theta = np.pi * (1.0 + 5.0**0.5) * i
    return np.stack(
        [np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=1
    )


def decimate_hull(points: np.ndarray, tolerance_mm: float, n_directions: int = 4000) -> np.ndarray:
    """Indices of a subset of ``points`` (P, 3) mm whose hull has support error <= tolerance_mm."""
    pts = np.asarray(points, dtype=np.float64)
    if tolerance_mm <= 0:
        return np.arange(len(pts))
    h = pts @ fibonacci_sphere(n_directions).T  # (P, D) support values
    h_full = h.max(axis=0)
    sel = sorted({int(i) for a in range(3) for i in (pts[:, a].argmin(), pts[:, a].argmax())})
    h_sub = h[sel].max(axis=0)
    while True:
        err = h_full - h_sub
        k = int(err.argmax())
        if err[k] <= tolerance_mm:
            break
        i = int(h[:, k].argmax())
        sel.append(i)
        h_sub = np.maximum(h_sub, h[i])
    return np.array(sorted(set(sel)))


@dataclass(frozen=True)
class PackedHulls:
    """All parts' hull data concatenated, in rest coordinates (mm); ``*_start`` are (J+1,) offsets.

    ``points`` (P, 3); ``planes`` (F, 4) as ``n_x, n_y, n_z, d`` (outward unit normal, ``n·x <= d``
    inside); ``edges`` (E, 4) int32 as vertex a, vertex b (part-local indices), face f, face g
    (part-local); ``spheres`` (J, 4) as centre xyz, radius.
    """

    points: np.ndarray
    point_start: np.ndarray
    planes: np.ndarray
    face_start: np.ndarray
    edges: np.ndarray
    edge_start: np.ndarray
    spheres: np.ndarray

    @property
    def n_parts(self) -> int:
        return len(self.point_start) - 1

    def part_points(self, j: int) -> np.ndarray:
        return self.points[self.point_start[j] : self.point_start[j + 1]]


def _hull_part(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points, planes (F, 4) and edges (E, 4) of the convex hull of ``p`` (P, 3)."""
    hull = ConvexHull(p)
    keep = np.unique(hull.simplices)
    remap = np.full(len(p), -1)
    remap[keep] = np.arange(len(keep))
    pts = p[keep]
    tri = remap[hull.simplices]
    planes = np.empty((len(tri), 4))
    planes[:, :3] = hull.equations[:, :3]  # outward unit normals: n·x + off <= 0 inside
    planes[:, 3] = -hull.equations[:, 3]
    # undirected edges -> the two faces sharing them
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    f = np.tile(np.arange(len(tri)), 3)
    e.sort(axis=1)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e, f = e[order], f[order]
    if len(e) % 2 or not (np.all(e[0::2] == e[1::2])):
        raise ValueError("part hull is not a closed 2-manifold triangulation")
    edges = np.concatenate([e[0::2], f[0::2, None], f[1::2, None]], axis=1).astype(np.int32)
    return pts, planes, edges


def pack_hulls(part_points: tuple[np.ndarray, ...] | list[np.ndarray], tolerance_mm: float) -> PackedHulls:
    """Prepare every part's hull (decimated to ``tolerance_mm``) for the rasteriser."""
    pts_l, planes_l, edges_l, spheres = [], [], [], []
    for p in part_points:
        p = np.asarray(p, dtype=np.float64)
        sub = p[decimate_hull(p, tolerance_mm)]
        pts, planes, edges = _hull_part(sub)
        lo, hi = pts.min(0), pts.max(0)
        centre = 0.5 * (lo + hi)
        radius = float(np.linalg.norm(pts - centre, axis=1).max())
        pts_l.append(pts)
        planes_l.append(planes)
        edges_l.append(edges)
        spheres.append([*centre, radius])

    def start(arrs: list[np.ndarray]) -> np.ndarray:
        return np.concatenate([[0], np.cumsum([len(a) for a in arrs])]).astype(np.int64)

    return PackedHulls(
        points=np.ascontiguousarray(np.concatenate(pts_l)),
        point_start=start(pts_l),
        planes=np.ascontiguousarray(np.concatenate(planes_l)),
        face_start=start(planes_l),
        edges=np.ascontiguousarray(np.concatenate(edges_l)),
        edge_start=start(edges_l),
        spheres=np.array(spheres),
    )
