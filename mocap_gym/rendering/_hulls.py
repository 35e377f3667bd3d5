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
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=1)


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
    (part-local; ``a -> b`` is counter-clockwise in ``f`` seen from outside); half-edges
    ``he_origin``, ``he_twin`` (3F,) (part-local; part ``j``'s start at ``3 * face_start[j]``) and
    ``vert_he`` (P,) as in :func:`_hull_part`; ``spheres`` (J, 4) as centre xyz, radius.
    """

    points: np.ndarray
    point_start: np.ndarray
    planes: np.ndarray
    face_start: np.ndarray
    edges: np.ndarray
    edge_start: np.ndarray
    spheres: np.ndarray
    he_origin: np.ndarray
    he_twin: np.ndarray
    vert_he: np.ndarray

    @property
    def n_parts(self) -> int:
        return len(self.point_start) - 1

    def part_points(self, j: int) -> np.ndarray:
        return self.points[self.point_start[j] : self.point_start[j + 1]]


def _hull_part(p: np.ndarray) -> tuple:
    """Points, planes (F, 4), oriented edges (E, 4) and half-edges of the hull of ``p`` (P, 3).

    Triangles are wound counter-clockwise seen from outside; each edge ``(a, b, f, g)`` runs
    ``a -> b`` in face ``f`` (and ``b -> a`` in face ``g``). Half-edges: ``3 f + c`` runs from
    corner ``c`` of face ``f`` to corner ``c + 1``; ``he_origin``, ``he_twin`` (3F,) and
    ``vert_he`` (P,), one half-edge leaving each vertex (all part-local indices).
    """
    hull = ConvexHull(p)
    keep = np.unique(hull.simplices)
    remap = np.full(len(p), -1)
    remap[keep] = np.arange(len(keep))
    pts = p[keep]
    tri = remap[hull.simplices]
    normal = hull.equations[:, :3]  # outward unit normals: n·x + off <= 0 inside
    cross = np.cross(pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]])
    flip = np.einsum("fa,fa->f", cross, normal) < 0
    tri[flip] = tri[flip][:, ::-1]
    planes = np.empty((len(tri), 4))
    planes[:, :3] = normal
    planes[:, 3] = -hull.equations[:, 3]
    # directed half-edges a -> b of face f; pair each with its twin b -> a
    a = np.concatenate([tri[:, 0], tri[:, 1], tri[:, 2]])
    b = np.concatenate([tri[:, 1], tri[:, 2], tri[:, 0]])
    f = np.tile(np.arange(len(tri)), 3)
    n = len(pts)
    twin = {int(k): i for i, k in enumerate(b * n + a)}
    if len(twin) != len(a):
        raise ValueError("part hull is not a closed, consistently wound triangulation")
    twin_of = np.array([twin[int(k)] for k in a * n + b], dtype=np.int32)
    # half-edge i = 3 f + c runs tri[f, c] -> tri[f, (c + 1) % 3]; index layout matches a/b
    # above only after reordering from "column-major" (c * F + f) to "face-major" (3 f + c)
    F = len(tri)
    perm = (np.arange(3 * F) % 3) * F + np.arange(3 * F) // 3  # face-major -> column-major
    inv = np.empty_like(perm)
    inv[perm] = np.arange(3 * F)
    he_origin = a[perm].astype(np.int32)
    he_twin = inv[twin_of[perm]].astype(np.int32)
    vert_he = np.full(n, -1, dtype=np.int32)
    vert_he[he_origin[::-1]] = np.arange(3 * F, dtype=np.int32)[::-1]
    if np.any(vert_he < 0):
        raise ValueError("part hull has a vertex without faces")
    edges = []
    for i in range(len(a)):
        if a[i] < b[i]:
            j = twin.get(int(a[i] * n + b[i]))
            if j is None:
                raise ValueError("part hull is not a closed 2-manifold triangulation")
            edges.append((a[i], b[i], f[i], f[j]))
    if 2 * len(edges) != len(a):
        raise ValueError("part hull is not a closed 2-manifold triangulation")
    return pts, planes, np.array(edges, dtype=np.int32), (he_origin, he_twin, vert_he)


def pack_hulls(
    part_points: tuple[np.ndarray, ...] | list[np.ndarray], tolerance_mm: float
) -> PackedHulls:
    """Prepare every part's hull (decimated to ``tolerance_mm``) for the rasteriser."""
    pts_l, planes_l, edges_l, spheres, hes = [], [], [], [], []
    for p in part_points:
        p = np.asarray(p, dtype=np.float64)
        sub = p[decimate_hull(p, tolerance_mm)]
        pts, planes, edges, he = _hull_part(sub)
        hes.append(he)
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
        he_origin=np.concatenate([h[0] for h in hes]),
        he_twin=np.concatenate([h[1] for h in hes]),
        vert_he=np.concatenate([h[2] for h in hes]),
    )
