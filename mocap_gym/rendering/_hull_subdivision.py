"""The tracking model's hulls refined for distorted cameras (:mod:`mocap_gym.rendering.pyrender_backend`).

A rasteriser draws straight edges straight; through a distorting lens an edge bends by its
sagitta (∝ length²). The pyrender backend therefore draws each part's hull at a subdivision
level whose projected edges are short enough (see its module docstring and docs/rendering.md):

* :func:`subdivide`: split every edge longer than a bound at its midpoint, conforming (no
  T-junctions), until none is;
* :func:`unique_edges`: the unique undirected edges of a triangle mesh;
* :class:`Hull`: one part at one level (rest-pose points, faces, edges), :data:`MAX_LEVEL` the
  finest level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MAX_LEVEL", "Hull", "subdivide", "unique_edges"]

#: Finest subdivision level of a hull (each level halves the edge bound).
MAX_LEVEL = 6


def unique_edges(faces: np.ndarray) -> np.ndarray:
    """Unique undirected edges (E, 2) of triangles (F, 3)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def subdivide(
    points: np.ndarray, faces: np.ndarray, max_len: float
) -> tuple[np.ndarray, np.ndarray]:
    """Split every edge longer than ``max_len`` at its midpoint until none is (same surface).

    Conforming: a split edge is split in both its triangles, which become 2, 3 or 4 triangles
    (1, 2 or 3 split edges), so there are no T-junctions (no cracks). Winding is kept.
    """
    P = np.asarray(points, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    for _ in range(64):
        key = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2), axis=2).reshape(-1, 2)
        uniq, inv = np.unique(key, axis=0, return_inverse=True)
        long = np.linalg.norm(P[uniq[:, 0]] - P[uniq[:, 1]], axis=1) > max_len
        if not long.any():
            return P, F
        mid = np.full(len(uniq), -1, dtype=np.int64)
        mid[long] = len(P) + np.arange(int(long.sum()))
        P = np.concatenate([P, 0.5 * (P[uniq[long, 0]] + P[uniq[long, 1]])])
        M = mid[inv.reshape(-1)].reshape(-1, 3)  # midpoint of edge k = (v_k, v_k+1), or -1
        split = M >= 0
        count = split.sum(axis=1)
        # rotate each face so that one split edge is edge 0, or the one unsplit edge is edge 2
        shift = np.zeros(len(F), dtype=np.int64)
        shift[count == 1] = np.argmax(split[count == 1], axis=1)
        shift[count == 2] = (np.argmin(split[count == 2], axis=1) + 1) % 3
        idx = (shift[:, None] + np.arange(3)) % 3
        F, M = np.take_along_axis(F, idx, axis=1), np.take_along_axis(M, idx, axis=1)
        a, b, c = F.T
        m0, m1, m2 = M.T
        new = [F[count == 0]]
        s = count == 1
        new += [np.stack([a, m0, c], 1)[s], np.stack([m0, b, c], 1)[s]]
        s = count == 2
        short = np.linalg.norm(P[a] - P[np.maximum(m1, 0)], axis=1) <= np.linalg.norm(
            P[np.maximum(m0, 0)] - P[c], axis=1
        )
        t = s & short  # the quad a, m0, m1, c cut along a-m1, else along m0-c
        new += [
            np.stack([m0, b, m1], 1)[s],
            np.stack([a, m0, m1], 1)[t],
            np.stack([a, m1, c], 1)[t],
        ]
        t = s & ~short
        new += [np.stack([a, m0, c], 1)[t], np.stack([m0, m1, c], 1)[t]]
        s = count == 3
        new += [np.stack(f, 1)[s] for f in ((a, m0, m2), (m0, b, m1), (m2, m1, c), (m0, m1, m2))]
        F = np.concatenate(new)
    raise RuntimeError("hull subdivision did not converge")  # pragma: no cover


@dataclass
class Hull:
    """One tracking-model part at one subdivision level, in rest-pose world coordinates."""

    points: np.ndarray  # (P, 3) mm
    faces: np.ndarray  # (F, 3)
    edges: np.ndarray  # (E, 2)
