"""A decimated copy of the recorded subject's mesh, for small images (``docs/format.md``).

At the small suites' resolution the subject covers a few thousand pixels, far fewer than the
skinned mesh's 26,756 triangles, and the GL rasteriser's time grows with the triangle count.
:func:`decimate_subject` keeps a subset of the mesh's own vertices and a coarser triangulation
of them: each kept vertex is skinned, coloured and shadowed exactly as in the full mesh (the
same rows of :meth:`~mocap_gym.body.mesh.BodyModel.skin`), only the surface between them is
coarser.

The triangulation is the quadric decimation of ``fast_simplification`` applied to the subject's
rest mesh; each vertex it places is snapped to the nearest vertex of the full mesh, and the
triangles that snapping makes degenerate are dropped.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["decimate_subject"]


@functools.cache
def _decimate(subject: str, n_faces: int) -> tuple[np.ndarray, np.ndarray]:
    import fast_simplification
    from scipy.spatial import cKDTree

    from mocap_gym.body.mesh import load_body

    body = load_body(subject)
    verts, faces = body.vertices, body.faces
    reduction = 1.0 - n_faces / len(faces)
    pts, tri = fast_simplification.simplify(
        np.ascontiguousarray(verts, np.float32), np.ascontiguousarray(faces, np.int32), reduction
    )
    _, nearest = cKDTree(verts).query(pts)
    tri = nearest[tri]
    keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    tri = tri[keep]
    index, inverse = np.unique(tri, return_inverse=True)
    out_faces = inverse.reshape(tri.shape).astype(np.int64)
    for a in (index, out_faces):
        a.setflags(write=False)
    return index.astype(np.int64), out_faces


def decimate_subject(subject: str, n_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """The subject's mesh with about ``n_faces`` triangles.

    Returns ``index`` (P,) int64, the kept vertices of the full mesh (sorted), and ``faces``
    (F, 3) int64 into ``index`` (F <= ``n_faces``). Draw ``skin(poses)[:, index]`` with
    ``faces``; computed once per subject and size. ``ValueError`` for an ``n_faces`` outside
    [100, the full mesh's triangle count).
    """
    from mocap_gym.body.mesh import load_body

    full = len(load_body(subject).faces)
    if isinstance(n_faces, bool) or not isinstance(n_faces, (int, np.integer)):
        raise ValueError(f"n_faces must be an integer, got {n_faces!r}")
    if not 100 <= n_faces < full:
        raise ValueError(f"n_faces must be in [100, {full}) triangles, got {n_faces}")
    return _decimate(subject, int(n_faces))
