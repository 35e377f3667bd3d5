"""numba kernels of the fast backend: FK, posing, projection, contour rasterisation, reduction.

One compiled call handles a whole batch of N candidates (no Python loop per candidate). Per
candidate: forward kinematics (the same maths as :meth:`mocap_gym.body.skeleton.Skeleton.forward`),
then per camera and part:

1. the part's rigid map into the camera frame, ``Xc = A x + t`` for rest points ``x``;
2. near plane: if any hull vertex has depth ``<= near`` (mm) the part is **dropped** in that
   camera (not drawn; a bounding sphere test skips the per-vertex check in the usual case);
3. the camera centre in rest coordinates, ``c = -Aᵀ t``, classifies every hull face as front- or
   back-facing (``n · c > d``); edges between the two kinds are the contour;
4. the contour edges' end points are projected (Bouguet distortion included) and the edges are
   scan-converted: for each image row ``y`` (pixel centres at integers) the crossings' min and
   max give the part's span ``[xl, xr)``;
5. coverage rule, that of an exact rasteriser with the top-left convention: pixel ``(y, x)`` is
   covered when its centre is inside, i.e. rows ``ceil(ymin) <= y < ceil(ymax)`` and columns
   ``ceil(xl) <= x < ceil(xr)``; spans are clipped to the image.

The spans of the 16 parts are bucketed per row; ``counts`` sorts and merges each row's spans (a
pixel covered by several parts counts once) and sums ``|M|`` and ``|M ∧ F|`` from the
foreground's per-row prefix sums, never touching a mask; ``render`` paints the same spans.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path


def _ensure_numba_cache_dir() -> None:
    """Point numba's cache at a user cache directory when the package directory is read-only."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here = Path(__file__).resolve().parent
    probe = here / "__pycache__"
    try:
        probe.mkdir(exist_ok=True)
        ok = os.access(probe, os.W_OK)
    except OSError:
        ok = False
    if ok:
        return
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    if not os.access(os.path.dirname(base) if not os.path.isdir(base) else base, os.W_OK):
        base = tempfile.gettempdir()
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(base, "mocap_gym", "numba")
    if "numba" in sys.modules:
        from numba.core import config

        config.reload_config()


_ensure_numba_cache_dir()

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

#: ``upto`` stages of :func:`counts_kernel`, for the benchmark's breakdown.
STAGE_FK, STAGE_PROJECT, STAGE_RASTER, STAGE_ALL = 1, 2, 3, 4


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True, inline="always")
def _project(A, t, x, y, z, fc, cc, alpha, kc):
    """Rest point (x, y, z) through the part/camera map and Bouguet's model: (u, v)."""
    X = A[0, 0] * x + A[0, 1] * y + A[0, 2] * z + t[0]
    Y = A[1, 0] * x + A[1, 1] * y + A[1, 2] * z + t[1]
    Z = A[2, 0] * x + A[2, 1] * y + A[2, 2] * z + t[2]
    xn = X / Z
    yn = Y / Z
    r2 = xn * xn + yn * yn
    radial = 1.0 + r2 * (kc[0] + r2 * (kc[1] + r2 * kc[4]))
    xy2 = 2.0 * xn * yn
    xd = xn * radial + kc[2] * xy2 + kc[3] * (r2 + 2.0 * xn * xn)
    yd = yn * radial + kc[2] * (r2 + 2.0 * yn * yn) + kc[3] * xy2
    return fc[0] * (xd + alpha * yd) + cc[0], fc[1] * yd + cc[1]


@njit(cache=True, nogil=True)
def _camera_buckets(
    rot, pos, rest, Rv, Tv, fc, cc, alpha, kc, width, height, near,
    points, point_start, planes, face_start, edges, edge_start, spheres,
    A, b, t, front, pu, pv, pstamp, xl, xr, rstamp, stamp,
    bs, be, bc, upto,
):  # fmt: skip
    """Spans of every part of one candidate in one camera, bucketed per row.

    Writes ``bs[r, k], be[r, k]`` (inclusive columns) and ``bc[r]`` (count) for touched rows and
    returns ``(row0, row1, stamp)``: the touched row range (row0 > row1: none) and the updated
    stamp counter. ``bc`` must be zero on entry for every row; the caller resets it.
    """
    nj = rot.shape[0]
    row0 = height
    row1 = -1
    for j in range(nj):
        # part -> camera map: A = Rv rot_j, t = Rv (pos_j - rot_j rest_j) + Tv
        for a in range(3):
            acc = pos[j, a]
            for c in range(3):
                acc -= rot[j, a, c] * rest[j, c]
            b[a] = acc
        for a in range(3):
            acc = Tv[a]
            for c in range(3):
                acc += Rv[a, c] * b[c]
                s = 0.0
                for d in range(3):
                    s += Rv[a, d] * rot[j, d, c]
                A[a, c] = s
            t[a] = acc
        if upto < 2:
            continue
        p0 = point_start[j]
        p1 = point_start[j + 1]
        # near plane: bounding sphere first, vertices only when it straddles
        zc = A[2, 0] * spheres[j, 0] + A[2, 1] * spheres[j, 1] + A[2, 2] * spheres[j, 2] + t[2]
        if zc - spheres[j, 3] <= near:
            behind = False
            for p in range(p0, p1):
                z = A[2, 0] * points[p, 0] + A[2, 1] * points[p, 1] + A[2, 2] * points[p, 2] + t[2]
                if z <= near:
                    behind = True
                    break
            if behind:
                continue
        # camera centre in rest coordinates: c = -Aᵀ t
        c0 = -(A[0, 0] * t[0] + A[1, 0] * t[1] + A[2, 0] * t[2])
        c1 = -(A[0, 1] * t[0] + A[1, 1] * t[1] + A[2, 1] * t[2])
        c2 = -(A[0, 2] * t[0] + A[1, 2] * t[1] + A[2, 2] * t[2])
        f0 = face_start[j]
        nf = face_start[j + 1] - f0
        for f in range(nf):
            q = f0 + f
            front[f] = (
                planes[q, 0] * c0 + planes[q, 1] * c1 + planes[q, 2] * c2 > planes[q, 3]
            )
        stamp += 1
        pr0 = height
        pr1 = -1
        for e in range(edge_start[j], edge_start[j + 1]):
            if front[edges[e, 2]] == front[edges[e, 3]]:
                continue
            ia = edges[e, 0]
            ib = edges[e, 1]
            if pstamp[ia] != stamp:
                q = p0 + ia
                pu[ia], pv[ia] = _project(
                    A, t, points[q, 0], points[q, 1], points[q, 2], fc, cc, alpha, kc
                )
                pstamp[ia] = stamp
            if pstamp[ib] != stamp:
                q = p0 + ib
                pu[ib], pv[ib] = _project(
                    A, t, points[q, 0], points[q, 1], points[q, 2], fc, cc, alpha, kc
                )
                pstamp[ib] = stamp
            if upto < 3:
                continue
            ua, va, ub, vb = pu[ia], pv[ia], pu[ib], pv[ib]
            if va == vb:
                continue
            if va > vb:
                ua, va, ub, vb = ub, vb, ua, va
            # rows ceil(va) .. ceil(vb) - 1, clipped to the image
            fa = max(va, -1.0)
            fb = min(vb, height + 1.0)
            r0 = max(int(np.ceil(fa)), 0)
            r1 = min(int(np.ceil(fb)) - 1, height - 1)
            if r0 > r1:
                continue
            slope = (ub - ua) / (vb - va)
            for r in range(r0, r1 + 1):
                x = ua + (r - va) * slope
                if rstamp[r] != stamp:
                    rstamp[r] = stamp
                    xl[r] = x
                    xr[r] = x
                else:
                    if x < xl[r]:
                        xl[r] = x
                    if x > xr[r]:
                        xr[r] = x
            if r0 < pr0:
                pr0 = r0
            if r1 > pr1:
                pr1 = r1
        if upto < 3:
            continue
        wmax = width + 1.0
        for r in range(pr0, pr1 + 1):
            if rstamp[r] != stamp:
                continue
            a = max(xl[r], -1.0)
            bb = min(xr[r], wmax)
            if not a <= bb:  # also false for NaN
                continue
            s = max(int(np.ceil(a)), 0)
            en = min(int(np.ceil(bb)) - 1, width - 1)
            if s > en:
                continue
            k = bc[r]
            bs[r, k] = s
            be[r, k] = en
            bc[r] = k + 1
            if r < row0:
                row0 = r
            if r > row1:
                row1 = r
    return row0, row1, stamp


@njit(cache=True, nogil=True)
def _reduce_rows(bs, be, bc, row0, row1, prefix_v):
    """|M| and |M ∧ F| of the bucketed spans (rows row0..row1); resets ``bc`` on those rows."""
    area = 0
    overlap = 0
    for r in range(row0, row1 + 1):
        k = bc[r]
        if k == 0:
            continue
        bc[r] = 0
        srow = bs[r]
        erow = be[r]
        # insertion sort by start (k <= number of parts)
        for i in range(1, k):
            s = srow[i]
            e = erow[i]
            m = i - 1
            while m >= 0 and srow[m] > s:
                srow[m + 1] = srow[m]
                erow[m + 1] = erow[m]
                m -= 1
            srow[m + 1] = s
            erow[m + 1] = e
        pre = prefix_v[r]
        cs = srow[0]
        ce = erow[0]
        for i in range(1, k):
            s = srow[i]
            e = erow[i]
            if s > ce + 1:
                area += ce - cs + 1
                overlap += pre[ce + 1] - pre[cs]
                cs = s
                ce = e
            elif e > ce:
                ce = e
        area += ce - cs + 1
        overlap += pre[ce + 1] - pre[cs]
    return area, overlap


@njit(cache=True, nogil=True)
def _scratch(nj, height, max_p, max_f):
    """Scratch buffers of one worker (allocated once per batch)."""
    return (
        np.empty((nj, 3, 3)),  # rot
        np.empty((nj, 3)),  # pos
        np.empty((3, 3)),  # m
        np.empty((3, 3)),  # loc
        np.empty((3, 3)),  # A
        np.empty(3),  # b
        np.empty(3),  # t
        np.empty(max_f, dtype=np.bool_),  # front
        np.empty(max_p),  # pu
        np.empty(max_p),  # pv
        np.zeros(max_p, dtype=np.int64),  # pstamp
        np.empty(height),  # xl
        np.empty(height),  # xr
        np.zeros(height, dtype=np.int64),  # rstamp
        np.empty((height, nj), dtype=np.int32),  # bs
        np.empty((height, nj), dtype=np.int32),  # be
        np.zeros(height, dtype=np.int32),  # bc
    )


@njit(cache=True, nogil=True)
def counts_kernel(
    poses, frames, offsets, parents, rest,
    R, T, fc, cc, alpha, kc, width, height, near,
    points, point_start, planes, face_start, edges, edge_start, spheres, max_p, max_f,
    prefix, out, upto,
):  # fmt: skip
    """out (N, V, 2) int64 <- |M|, |M ∧ F| of poses (N, 51) against prefix (V, H, W + 1).

    ``upto`` < 4 stops after a stage (1 FK, 2 + posing and contour projection, 3 + edge
    scan conversion) for timing; ``out`` is then zero.
    """
    nj = frames.shape[0]
    nv = R.shape[0]
    (rot, pos, m, loc, A, b, t, front, pu, pv, pstamp, xl, xr, rstamp, bs, be, bc) = _scratch(
        nj, height, max_p, max_f
    )
    stamp = 0
    for n in range(poses.shape[0]):
        _fk(poses[n], frames, offsets, parents, rot, pos, m, loc)
        for v in range(nv):
            out[n, v, 0] = 0
            out[n, v, 1] = 0
            if upto < 2:
                continue
            row0, row1, stamp = _camera_buckets(
                rot, pos, rest, R[v], T[v], fc[v], cc[v], alpha[v], kc[v], width, height, near,
                points, point_start, planes, face_start, edges, edge_start, spheres,
                A, b, t, front, pu, pv, pstamp, xl, xr, rstamp, stamp, bs, be, bc, upto,
            )  # fmt: skip
            if upto < 4:
                for r in range(row0, row1 + 1):
                    bc[r] = 0
                continue
            area, overlap = _reduce_rows(bs, be, bc, row0, row1, prefix[v])
            out[n, v, 0] = area
            out[n, v, 1] = overlap


@njit(cache=True, nogil=True)
def render_kernel(
    poses, frames, offsets, parents, rest,
    R, T, fc, cc, alpha, kc, width, height, near,
    points, point_start, planes, face_start, edges, edge_start, spheres, max_p, max_f,
    masks,
):  # fmt: skip
    """masks (N, V, H, W) bool, zeroed by the caller <- the spans of :func:`counts_kernel`."""
    nj = frames.shape[0]
    nv = R.shape[0]
    (rot, pos, m, loc, A, b, t, front, pu, pv, pstamp, xl, xr, rstamp, bs, be, bc) = _scratch(
        nj, height, max_p, max_f
    )
    stamp = 0
    for n in range(poses.shape[0]):
        _fk(poses[n], frames, offsets, parents, rot, pos, m, loc)
        for v in range(nv):
            row0, row1, stamp = _camera_buckets(
                rot, pos, rest, R[v], T[v], fc[v], cc[v], alpha[v], kc[v], width, height, near,
                points, point_start, planes, face_start, edges, edge_start, spheres,
                A, b, t, front, pu, pv, pstamp, xl, xr, rstamp, stamp, bs, be, bc, 4,
            )  # fmt: skip
            mv = masks[n, v]
            for r in range(row0, row1 + 1):
                for k in range(bc[r]):
                    mv[r, bs[r, k] : be[r, k] + 1] = True
                bc[r] = 0


@njit(cache=True, nogil=True)
def fitness_kernel(counts, fg_area, out):
    """out (N,) <- mean over cameras of f_v from counts (N, V, 2) and |F| (V,) (SPEC §3)."""
    nv = counts.shape[1]
    for n in range(counts.shape[0]):
        acc = 0.0
        for v in range(nv):
            m = counts[n, v, 0]
            o = counts[n, v, 1]
            f = fg_area[v]
            if m == 0:
                t1 = 0.0 if f == 0 else 0.5
            else:
                t1 = (m - o) / (2.0 * m)
            if f == 0:
                t2 = 0.0 if m == 0 else 0.5
            else:
                t2 = (f - o) / (2.0 * f)
            acc += t1 + t2
        out[n] = acc / nv
