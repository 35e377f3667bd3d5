"""numba kernels of the fast backend: FK, posing, projection, contour rasterisation, reduction.

One compiled call handles a whole batch of N candidates (no Python loop per candidate). Per
candidate: forward kinematics (the compiled twin of
:meth:`mocap_gym.body.skeleton.Skeleton.forward`, :mod:`mocap_gym.body._kernels`),
then per camera and part:

1. the part's rigid map into the camera frame, ``Xc = A x + t`` for rest points ``x``;
2. near plane: if any hull vertex has depth ``<= near`` (mm) the part is **dropped** in that
   camera (not drawn; a bounding sphere test skips the per-vertex check in the usual case);
3. the camera centre in rest coordinates, ``c = -Aᵀ t``, classifies every hull face as front- or
   back-facing (``n · c > d``, one vectorised pass); edges between the two kinds are the
   contour, a closed loop. A contour vertex is found by hill climbing ``X/Z`` on the vertex
   graph (from the previous candidate's answer), then the loop is walked on the half-edge
   tables (:func:`_contour_loop`; global uint32 indices, so that indexing needs no negative-index
   wrap-around), with a brute-force scan of every edge as the fallback for degenerate geometry;
4. the contour vertices are projected (Bouguet distortion included) and the edges are
   scan-converted: for each image row ``y`` (pixel centres at integers) the minimum crossing of
   the left chain and the maximum of the right chain give the part's span ``[xl, xr)`` (order
   independent, so the result does not depend on where the walk started);
5. coverage rule, that of an exact rasteriser with the top-left convention: pixel ``(y, x)`` is
   covered when its centre is inside, i.e. rows ``ceil(ymin) <= y < ceil(ymax)`` and columns
   ``ceil(xl) <= x < ceil(xr)``; spans are clipped to the image.

The spans of the 16 parts are set as bits, 64 columns a word (a pixel covered by several parts
is one bit: the union for free); ``|M|`` and ``|M ∧ F|`` are the popcounts of those words and of
their AND with the foreground's bits (:attr:`mocap_gym.rendering.foreground.Foreground.row_bits`),
never touching a mask; ``render`` paints the same bits. With the fitness asked for, eq. 4 and the
mean over cameras are computed in the same call (:func:`mocap_gym.fitness._kernels.silhouette_into`, the float operations
of :func:`mocap_gym.fitness.fitness_from_counts` and numpy's mean).

Everything the per-part loop needs is inlined into :func:`parts_kernel` (a call of more than 30
arguments cannot be inlined, and a call per camera or part cost reference counting of its
array arguments). Rows are converted to int only after clamping to ``[-1, H + 1]`` (the
conversion of a projection beyond int64, a part centimetres in front of a camera and far to
its side, is undefined).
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
from llvmlite import ir  # noqa: E402
from numba import njit, types  # noqa: E402
from numba.cpython.unsafe.numbers import trailing_zeros  # noqa: E402
from numba.extending import intrinsic  # noqa: E402

from mocap_gym.body._kernels import _fk  # noqa: E402
from mocap_gym.cameras._kernels import distort_normalised  # noqa: E402
from mocap_gym.fitness._kernels import silhouette_into  # noqa: E402

#: ``upto`` stages of :func:`parts_kernel`, for the benchmark's breakdown (1 FK, 2 + posing,
#: contours and their projection, 3 + scan conversion into span bits, 4 + counting the bits).
STAGE_FK, STAGE_PROJECT, STAGE_RASTER, STAGE_ALL = 1, 2, 3, 4


@njit(cache=True, nogil=True, inline="always")
def _project(M, x, y, z):
    """Rest point (x, y, z) through the part/camera map and Bouguet's model: (u, v).

    The distortion is the camera model's one compiled twin,
    :func:`mocap_gym.cameras._kernels.distort_normalised`.

    ``M`` is the tuple (a00 .. a22, t0 .. t2, fx, fy, cx, cy, alpha, k1, k2, p1, p2, k3) of
    scalars (kept in registers rather than re-read from arrays).
    """
    a00, a01, a02, a10, a11, a12, a20, a21, a22, t0, t1, t2 = M[:12]
    fx, fy, cx, cy, alpha, k1, k2, p1, p2, k3 = M[12:]
    X = a00 * x + a01 * y + a02 * z + t0
    Y = a10 * x + a11 * y + a12 * z + t1
    Z = a20 * x + a21 * y + a22 * z + t2
    iz = 1.0 / Z
    return distort_normalised(X * iz, Y * iz, fx, fy, cx, cy, alpha, k1, k2, p1, p2, k3)


@njit(cache=True, nogil=True, inline="always")
def _next_he(h):
    """Next half-edge in the same triangle (half-edge 3 f + c -> 3 f + (c + 1) % 3)."""
    c = h % 3
    return h + 1 if c < 2 else h - 2


@njit(cache=True, nogil=True, inline="always")
def _scan_edge(ua, va, ub, vb, xlr, height):
    """Scan-convert the contour edge a -> b (front-face winding) into the row extents ``xlr``.

    With the front faces' winding, edges running down the image (``vb > va``) bound the
    silhouette on the left, edges running up on the right. Rows ``ceil(min v) .. ceil(max v) - 1``
    (half-open, top-left rule), clipped to the image. ``xlr[2 r]`` keeps the minimum left crossing
    of row ``r`` and ``xlr[2 r + 1]`` minus the maximum right crossing (both start at +inf), so
    the result does not depend on the order of the edges. Returns the rows written (r0 > r1: none).
    """
    if va == vb or not (va == va and vb == vb):  # horizontal, or not a number: no row
        return height, -1
    side = 0 if vb > va else 1
    if side:
        ua, va, ub, vb = ub, vb, ua, va
    sg = 1.0 - 2.0 * side
    # rows ceil(va) .. ceil(vb) - 1, clipped to the image; both ends are clamped to [-1, H + 1]
    # before the conversion to int (of a value beyond int64 undefined): the same rows
    hmax = height + 1.0
    r0 = max(int(np.ceil(min(max(va, -1.0), hmax))), 0)
    r1 = min(int(np.ceil(max(min(vb, hmax), -1.0))) - 1, height - 1)
    slope = (ub - ua) / (vb - va)
    x0 = (ua - va * slope) * sg
    slope *= sg
    # unsigned index (no negative-index wrap-around) and the row as a float counter (exact)
    i = np.uint64(2 * r0 + side)
    rf = float(r0)
    r = r0
    while r <= r1:  # a while loop: short trip counts, LLVM's vectorised range loop is slower
        xlr[i] = min(xlr[i], x0 + rf * slope)
        i += np.uint64(2)
        rf += 1.0
        r += 1
    return r0, r1


@njit(cache=True, nogil=True, inline="always")
def _project_scan_loop(M, points, loop, nc, pu, pv, xlr, height, upto):
    """Project the contour loop's vertices ``loop[:nc]`` (indices into ``points``) and scan its
    edges.

    Returns the rows written (r0 > r1: none); with ``upto < 3`` only projects.
    """
    for i in range(nc):
        q = loop[i]
        pu[i], pv[i] = _project(M, points[q, 0], points[q, 1], points[q, 2])
    pr0 = height
    pr1 = -1
    if upto < 3:
        return pr0, pr1
    ua = pu[nc - 1]
    va = pv[nc - 1]
    for i in range(nc):
        ub = pu[i]
        vb = pv[i]
        r0, r1 = _scan_edge(ua, va, ub, vb, xlr, height)
        if r0 <= r1:
            pr0 = min(pr0, r0)
            pr1 = max(pr1, r1)
        ua = ub
        va = vb
    return pr0, pr1


@njit(cache=True, nogil=True, inline="always")
def _contour_loop(
    M, points, front, he_next, he_dest, he_rot, he_tface, vert_he, start_cache, v, j, n_pts, cidx
):  # fmt: skip
    """The contour loop of part ``j`` in one camera: its vertices into ``cidx`` (in order, indices
    into ``points``); returns ``(ok, n)``, ok False when no simple loop was found.

    ``M`` as for :func:`_project`; ``front`` (F,) 1 for a front-facing face (every part's);
    half-edge tables as in :class:`mocap_gym.rendering.fast.FastRenderer` (global indices, uint32
    so that indexing needs no negative-index wrap-around).

    Start: the vertex extreme along the image x axis (max X/Z) is on the contour. Found by hill
    climbing on the hull's vertex graph from the last extreme of this part and camera
    (``start_cache[v, j]``, camera ``v``; a linear-fractional function on a convex polytope in front of the
    camera has no local maxima but the global one), so usually in a few steps. Then the walk:
    half-edges with a front face and a back twin face, in the front faces' winding; around each
    contour vertex rotate to the next one.
    """
    best = start_cache[v, j]
    bx = M[0] * points[best, 0] + M[1] * points[best, 1] + M[2] * points[best, 2] + M[9]
    bz = M[6] * points[best, 0] + M[7] * points[best, 1] + M[8] * points[best, 2] + M[11]
    for _ in range(n_pts):
        cand = best
        g0 = vert_he[best]
        g = g0
        for _ in range(256):
            nb = he_dest[g]
            X = M[0] * points[nb, 0] + M[1] * points[nb, 1] + M[2] * points[nb, 2] + M[9]
            Z = M[6] * points[nb, 0] + M[7] * points[nb, 1] + M[8] * points[nb, 2] + M[11]
            if X * bz > bx * Z:
                cand = nb
                bx = X
                bz = Z
            g = he_rot[g]
            if g == g0:
                break
        if cand == best:
            break
        best = cand
    start_cache[v, j] = best
    g0 = vert_he[best]
    h = g0
    found = False
    for _ in range(256):
        if front[h // np.uint32(3)] and not front[he_tface[h]]:
            found = True
            break
        h = he_rot[h]
        if h == g0:
            break
    if not found:
        return False, 0
    cidx[0] = best
    nc = 1
    for _ in range(2 * n_pts):
        g = he_next[h]  # leaves the end point of h, in the same (front) face
        nb = he_dest[h]
        if nb == best:
            return True, nc
        cidx[nc] = nb
        nc += 1
        found = False
        for _ in range(256):
            if not front[he_tface[g]]:
                found = True
                break
            g = he_rot[g]
        if not found:
            return False, nc
        h = g
    return False, nc


@intrinsic
def _popcount(typingctx, x):
    """The number of set bits of a uint64 (LLVM's ctpop: one instruction)."""
    sig = types.uint64(types.uint64)

    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.ctpop", [ir.IntType(64)])
        return builder.call(fn, args)

    return sig, codegen


@njit(cache=True, nogil=True, inline="always")
def _count_bits(bits, nw, row0, row1, wlo, whi, fg_v, count):
    """|M| and |M ∧ F| of the set bits (rows row0..row1, words wlo..whi; ``fg_v`` (H, nw) the
    foreground's bits), clearing them; (0, 0) without ``count``."""
    area = 0
    overlap = 0
    for r in range(row0, row1 + 1):
        o = r * nw
        if count:
            for w in range(wlo, whi + 1):
                x = bits[o + w]
                bits[o + w] = np.uint64(0)
                area += _popcount(x)
                overlap += _popcount(x & fg_v[r, w])
        else:
            for w in range(wlo, whi + 1):
                bits[o + w] = np.uint64(0)
    return np.int64(area), np.int64(overlap)


@njit(cache=True, nogil=True)
def _all_finite(poses):
    """True when every value of ``poses`` (N, D) is finite."""
    for n in range(poses.shape[0]):
        for i in range(poses.shape[1]):
            if not np.isfinite(poses[n, i]):
                return False
    return True


@njit(cache=True, nogil=True)
def _scratch(nj, height, nw, max_p, n_faces, max_e):
    """Scratch buffers of one worker (allocated once per batch)."""
    return (
        np.empty((nj, 3, 3)),  # rot
        np.empty((nj, 3)),  # pos
        np.empty((3, 3)),  # m
        np.empty((3, 3)),  # loc
        np.empty((3, 3)),  # A
        np.empty(3),  # b
        np.empty(3),  # t
        np.empty(n_faces, dtype=np.uint8),  # front: 1 for a front-facing face (all parts')
        np.empty(max_e, dtype=np.uint32),  # cidx: contour loop / contour edges (unsigned)
        np.empty(max_p + 1),  # pu: projected loop
        np.empty(max_p + 1),  # pv
        np.full(2 * height, np.inf),  # xlr
        np.zeros(height * nw, dtype=np.uint64),  # bits: covered columns, nw words per row
    )


@njit(cache=True, nogil=True)
def parts_kernel(
    poses, frames, offsets, parents, rest,
    R, T, fc, cc, alpha, kc, width, height, near,
    points, point_start, pnx, pny, pnz, pd, face_start, edges, edge_start, spheres,
    he_next, he_dest, he_rot, he_tface, vert_he, start_cache, max_p, max_f, max_e,
    fg_bits, out, masks, paint, upto, fg_area, fit, per_cam,
):  # fmt: skip
    """out (N, V, 2) int64 <- |M|, |M ∧ F| of poses (N, 51) against the foreground's bits
    ``fg_bits`` (V, H, ceil(W / 64)) uint64 (``Foreground.row_bits``).

    With ``paint`` the spans are also drawn into ``masks`` (N, V, H, W) bool, zeroed by the
    caller (any 4-d bool array when not painting). ``upto`` < 4 stops after a stage (1 FK,
    2 + posing and contour projection, 3 + edge scan conversion) for timing; ``out`` is then
    zero. With ``fit`` of length N, also the fitness (:func:`~mocap_gym.fitness._kernels.silhouette_into` of ``out``
    against ``fg_area`` (V,), per camera into ``per_cam`` (N, V)). Returns False, having done
    nothing, when a pose is not finite (the caller then raises).
    """
    nj = frames.shape[0]
    nv = R.shape[0]
    if not _all_finite(poses):
        return False
    nw = fg_bits.shape[2]
    ones = ~np.uint64(0)
    u1, u2, u6, u63, unw = np.uint64(1), np.uint64(2), np.uint64(6), np.uint64(63), np.uint64(nw)
    (rot, pos, m, loc, A, b, t, front, cidx, pu, pv, xlr, bits) = _scratch(
        nj, height, nw, max_p, pnx.shape[0], max_e
    )
    for n in range(poses.shape[0]):
        _fk(poses[n], frames, offsets, parents, rot, pos, m, loc)
        for v in range(nv):
            out[n, v, 0] = 0
            out[n, v, 1] = 0
            if upto < 2:
                continue
            # this candidate's silhouette in camera v: every part's spans as set bits, row r's
            # columns in words bits[r * nw : (r + 1) * nw] (the union of the parts for free);
            # rows row0..row1 and words wlo..whi touched. bits is zero and xlr +inf on entry
            # to each part (both restored below)
            row0 = height
            row1 = -1
            wlo = nw
            whi = -1
            inf = np.inf
            for j in range(nj):
                # part -> camera map: A = Rv rot_j, t = Rv (pos_j - rot_j rest_j) + Tv
                for a in range(3):
                    acc = pos[j, a]
                    for c in range(3):
                        acc -= rot[j, a, c] * rest[j, c]
                    b[a] = acc
                for a in range(3):
                    acc = T[v, a]
                    for c in range(3):
                        acc += R[v, a, c] * b[c]
                        s = 0.0
                        for d in range(3):
                            s += R[v, a, d] * rot[j, d, c]
                        A[a, c] = s
                    t[a] = acc
                if upto < 2:
                    continue
                p0 = point_start[j]
                # near plane: bounding sphere first, vertices only when it straddles
                zc = (
                    A[2, 0] * spheres[j, 0]
                    + A[2, 1] * spheres[j, 1]
                    + A[2, 2] * spheres[j, 2]
                    + t[2]
                )
                if zc - spheres[j, 3] <= near:
                    behind = False
                    for p in range(p0, point_start[j + 1]):
                        z = (
                            A[2, 0] * points[p, 0]
                            + A[2, 1] * points[p, 1]
                            + A[2, 2] * points[p, 2]
                            + t[2]
                        )
                        if z <= near:
                            behind = True
                            break
                    if behind:
                        continue
                # camera centre in rest coordinates: c = -Aᵀ t; front faces: n·c > d
                c0 = -(A[0, 0] * t[0] + A[1, 0] * t[1] + A[2, 0] * t[2])
                c1 = -(A[0, 1] * t[0] + A[1, 1] * t[1] + A[2, 1] * t[2])
                c2 = -(A[0, 2] * t[0] + A[1, 2] * t[1] + A[2, 2] * t[2])
                f0 = face_start[j]
                M = (
                    A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1], A[2, 2],
                    t[0], t[1], t[2], fc[v, 0], fc[v, 1], cc[v, 0], cc[v, 1], alpha[v], kc[v, 0], kc[v, 1], kc[v, 2], kc[v, 3], kc[v, 4],
                )  # fmt: skip
                # every face's side, in one branch-free (vectorisable) pass over the part's planes
                nf = face_start[j + 1] - f0
                ax = pnx[f0 : f0 + nf]
                ay = pny[f0 : f0 + nf]
                az = pnz[f0 : f0 + nf]
                ad = pd[f0 : f0 + nf]
                fr = front[f0 : f0 + nf]
                for qf in range(nf):  # 1: c above the face's plane (front-facing)
                    fr[qf] = ax[qf] * c0 + ay[qf] * c1 + az[qf] * c2 - ad[qf] > 0.0
                pr0 = height
                pr1 = -1
                ok, nc = _contour_loop(
                    M, points, front, he_next, he_dest, he_rot, he_tface, vert_he, start_cache, v, j,
                    point_start[j + 1] - p0, cidx,
                )  # fmt: skip
                if ok:
                    pr0, pr1 = _project_scan_loop(M, points, cidx, nc, pu, pv, xlr, height, upto)
                if not ok:
                    # degenerate geometry (no simple contour loop found): clear what the walk wrote
                    # and scan every contour edge on its own
                    for r in range(2 * pr0, 2 * pr1 + 2):
                        xlr[r] = inf
                    pr0 = height
                    pr1 = -1
                    k = 0
                    for e in range(edge_start[j], edge_start[j + 1]):
                        cidx[k] = e
                        k += front[f0 + edges[e, 2]] != front[f0 + edges[e, 3]]
                    for i in range(k):
                        e = cidx[i]
                        ia, ib = edges[e, 0], edges[e, 1]
                        if not front[f0 + edges[e, 2]]:
                            ia, ib = ib, ia
                        q = p0 + ia
                        ua, va = _project(M, points[q, 0], points[q, 1], points[q, 2])
                        q = p0 + ib
                        ub, vb = _project(M, points[q, 0], points[q, 1], points[q, 2])
                        if upto >= 3:
                            r0, r1 = _scan_edge(ua, va, ub, vb, xlr, height)
                            if r0 <= r1:
                                pr0 = min(pr0, r0)
                                pr1 = max(pr1, r1)
                if upto < 3:
                    continue
                wmax = width + 1.0
                r = pr0
                ui = np.uint64(2 * pr0)  # unsigned indices: no negative-index wrap-around
                uo = np.uint64(pr0 * nw)
                while r <= pr1:
                    a = max(xlr[ui], -1.0)
                    bb = min(-xlr[ui + u1], wmax)
                    xlr[ui] = inf
                    xlr[ui + u1] = inf
                    if a <= bb:  # false for NaN, and for rows only one side reached
                        s = max(int(np.ceil(a)), 0)
                        en = min(int(np.ceil(bb)) - 1, width - 1)
                        if s <= en:  # columns s..en of row r: set their bits
                            us = np.uint64(s)
                            ue = np.uint64(en)
                            ws = uo + (us >> u6)
                            we = uo + (ue >> u6)
                            lo = ones << (us & u63)
                            hi = ones >> (u63 - (ue & u63))
                            if ws == we:
                                bits[ws] |= lo & hi
                            else:
                                bits[ws] |= lo
                                w = ws + u1
                                while w < we:
                                    bits[w] = ones
                                    w += u1
                                bits[we] |= hi
                            row0 = min(row0, r)
                            row1 = max(row1, r)
                            wlo = min(wlo, s >> 6)
                            whi = max(whi, en >> 6)
                    r += 1
                    ui += u2
                    uo += unw
            if paint:
                mv = masks[n, v]
                for r in range(row0, row1 + 1):
                    for w in range(wlo, whi + 1):
                        word = bits[r * nw + w]
                        while word != 0:
                            mv[r, (w << 6) + trailing_zeros(word)] = True
                            word &= word - np.uint64(1)
            area, overlap = _count_bits(bits, nw, row0, row1, wlo, whi, fg_bits[v], upto >= 4)
            out[n, v, 0] = area
            out[n, v, 1] = overlap
    if fit.shape[0] == poses.shape[0]:
        silhouette_into(out, fg_area, fit, per_cam)
    return True
