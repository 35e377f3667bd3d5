"""Compiled (numba) twins of the body's kinematics, for the fast silhouette backend.

* :func:`fk_kernel` / :func:`_fk`: forward kinematics, the maths of
  :meth:`mocap_gym.body.skeleton.Skeleton.forward` (numpy, the reference);
* :func:`skin_kernel` / :func:`_skin`: linear blend skinning, the maths of
  :func:`mocap_gym.body.mesh.skin_vertices` (numpy, the reference).

Both are tested equal to their numpy originals (tests/test_body.py, tests/test_render_fast.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def _fk(pose, frames, offsets, parents, rot, pos, m, loc):
    """Forward kinematics of one pose (51,) into rot (J, 3, 3), pos (J, 3); m, loc scratch (3, 3)."""
    nj = frames.shape[0]
    for j in range(nj):
        rx = pose[3 + 3 * j]
        ry = pose[4 + 3 * j]
        rz = pose[5 + 3 * j]
        cx, cy, cz = np.cos(rx), np.cos(ry), np.cos(rz)
        sx, sy, sz = np.sin(rx), np.sin(ry), np.sin(rz)
        m[0, 0] = cz * cy
        m[0, 1] = cz * sy * sx - sz * cx
        m[0, 2] = cz * sy * cx + sz * sx
        m[1, 0] = sz * cy
        m[1, 1] = sz * sy * sx + cz * cx
        m[1, 2] = sz * sy * cx - cz * sx
        m[2, 0] = -sy
        m[2, 1] = cy * sx
        m[2, 2] = cy * cx
        # loc = C m Cᵀ
        for a in range(3):
            for d in range(3):
                acc = 0.0
                for b in range(3):
                    cb = 0.0
                    for c in range(3):
                        cb += m[b, c] * frames[j, d, c]
                    acc += frames[j, a, b] * cb
                loc[a, d] = acc
        p = parents[j]
        if p < 0:
            for a in range(3):
                pos[j, a] = pose[a]
                for d in range(3):
                    rot[j, a, d] = loc[a, d]
        else:
            for a in range(3):
                acc = pos[p, a]
                for b in range(3):
                    acc += rot[p, a, b] * offsets[j, b]
                pos[j, a] = acc
                for d in range(3):
                    acc = 0.0
                    for b in range(3):
                        acc += rot[p, a, b] * loc[b, d]
                    rot[j, a, d] = acc


@njit(cache=True, nogil=True)
def fk_kernel(poses, frames, offsets, parents, rot, pos):
    """Batched FK: poses (N, 51) -> rot (N, J, 3, 3), pos (N, J, 3) (outputs preallocated)."""
    m = np.empty((3, 3))
    loc = np.empty((3, 3))
    for n in range(poses.shape[0]):
        _fk(poses[n], frames, offsets, parents, rot[n], pos[n], m, loc)


@njit(cache=True, nogil=True)
def _skin(rot, pos, rest, verts, w_index, w_value, out):
    """out (3, P) <- LBS of rest vertices (P, 3): sum_k w_k (R_jk (x - rest_jk) + p_jk)."""
    nj = rot.shape[0]
    tj = np.empty((nj, 3))
    for j in range(nj):
        for a in range(3):
            acc = pos[j, a]
            for c in range(3):
                acc -= rot[j, a, c] * rest[j, c]
            tj[j, a] = acc
    for p in range(verts.shape[0]):
        x = verts[p, 0]
        y = verts[p, 1]
        z = verts[p, 2]
        o0 = 0.0
        o1 = 0.0
        o2 = 0.0
        for k in range(w_index.shape[1]):
            w = w_value[p, k]  # zero weights add zero: no branch
            j = w_index[p, k]
            o0 += w * (rot[j, 0, 0] * x + rot[j, 0, 1] * y + rot[j, 0, 2] * z + tj[j, 0])
            o1 += w * (rot[j, 1, 0] * x + rot[j, 1, 1] * y + rot[j, 1, 2] * z + tj[j, 1])
            o2 += w * (rot[j, 2, 0] * x + rot[j, 2, 1] * y + rot[j, 2, 2] * z + tj[j, 2])
        out[0, p] = o0
        out[1, p] = o1
        out[2, p] = o2


@njit(cache=True, nogil=True)
def skin_kernel(poses, frames, offsets, parents, rest, verts, w_index, w_value, out):
    """Batched FK + LBS: poses (N, 51) -> out (N, 3, P) skinned vertices (mm, preallocated)."""
    nj = frames.shape[0]
    rot = np.empty((nj, 3, 3))
    pos = np.empty((nj, 3))
    m = np.empty((3, 3))
    loc = np.empty((3, 3))
    for n in range(poses.shape[0]):
        _fk(poses[n], frames, offsets, parents, rot, pos, m, loc)
        _skin(rot, pos, rest, verts, w_index, w_value, out[n])
