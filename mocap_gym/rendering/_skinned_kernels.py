"""numba kernels of the fast backend's ``"skinned"`` geometry: a closed skinned mesh by winding.

One compiled call handles a batch of N candidates. Per candidate: forward kinematics (the
kernel of :mod:`mocap_gym.rendering._fast_kernels`), linear blend skinning of the mesh's
vertices (:mod:`mocap_gym.body._kernels`, the twin of :func:`mocap_gym.body.mesh.skin_vertices`) and every face's plane, then
per camera:

1. *facing*: a face (wound counter-clockwise seen from outside) is front-facing when the camera
   centre lies above its plane; a face with a vertex at depth ``<= near`` mm is not drawn;
2. every vertex is projected (Bouguet distortion included: the compiled projection of the
   ``parts`` geometry);
3. the *contour* is the set of edges whose two faces differ in facing. Oriented as in their
   front face they bound the union of the front faces, and for a closed mesh every ray through
   the silhouette enters it through a front face: the silhouette is where the contour's winding
   number (the number of front faces over a pixel) is positive. Per image row (pixel centres at
   integer ``v``; an edge crosses rows ``ceil(min v) <= y < ceil(max v)``) each contour edge
   adds ``+1`` (running down the image) or ``-1`` (running up) from column ``ceil(x)`` of its
   crossing ``x`` rightwards; the columns where the winding changes are flagged in a bit set per
   row, so a row is swept in column order without sorting. Covered columns are
   ``ceil(x_start) <= x < ceil(x_end)`` for each stretch of positive winding: the coverage rule
   of the ``parts`` geometry (a pixel is covered when its centre is inside);
4. the spans are summed against the foreground's per-row prefix sums (``|M|``, ``|M ∧ F|``)
   without touching a mask, or painted (``render``).

Only the contour (about 600 of 3,000 edges) is scan-converted, which keeps a non-convex mesh of
2,000 triangles within about 1.2-1.5x the time of the 16 convex hulls (docs/performance.md).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.cpython.unsafe.numbers import trailing_zeros

from mocap_gym.body._kernels import _fk, _skin
from mocap_gym.fitness._kernels import silhouette_into
from mocap_gym.rendering._fast_kernels import _all_finite, _project

#: ``upto`` stages of :func:`skinned_kernel`, for the benchmark's breakdown (as for ``parts``).
#: (1 FK + skinning + face planes, 2 + facing, 3 + projection, contour, scan and sweep,
#: 4 everything, with the counts written.)
STAGE_FK, STAGE_PROJECT, STAGE_RASTER, STAGE_ALL = 1, 2, 3, 4


@njit(cache=True, nogil=True, inline="always")
def _ceil(x):
    """ceil(x) as an int for x >= -1 (truncation plus one when x is above it; no libm call)."""
    t = int(x)
    return t + (t < x)


@njit(cache=True, nogil=True)
def _face_planes(world, faces, fn, fd):
    """Per face its (unnormalised) outward normal ``fn`` (3, F) and ``fd = fn · x_a`` (F,)."""
    wx = world[0]
    wy = world[1]
    wz = world[2]
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        e0 = wx[b] - wx[a]
        e1 = wy[b] - wy[a]
        e2 = wz[b] - wz[a]
        g0 = wx[c] - wx[a]
        g1 = wy[c] - wy[a]
        g2 = wz[c] - wz[a]
        n0 = e1 * g2 - e2 * g1
        n1 = e2 * g0 - e0 * g2
        n2 = e0 * g1 - e1 * g0
        fn[0, f] = n0
        fn[1, f] = n1
        fn[2, f] = n2
        fd[f] = n0 * wx[a] + n1 * wy[a] + n2 * wz[a]


@njit(cache=True, nogil=True, error_model="numpy")
def _camera_spans(
    world, Rv, Tv, fc, cc, alpha, kc, centre, width, height, near, faces, edges, fn, fd,
    pu, pv, front, cidx, er0, er1, ex0, eslope, edir, diff, bits, prefix_v, mask_v, paint, upto,
):  # fmt: skip
    """|M| and |M ∧ F| of the skinned mesh in one camera (see the module docstring).

    ``world`` (3, P) skinned vertices and ``fn`` (3, F), ``fd`` (F,) the face planes (mm);
    ``centre`` (3,) the camera centre (world, mm); ``prefix_v`` (H, W + 1) the foreground's
    per-row prefix sums; with ``paint`` the silhouette is also set in ``mask_v`` (H, W).
    Scratch: ``pu``/``pv`` (P,) projections, ``front`` (F,), ``cidx`` and the ``e*`` arrays (E,)
    per contour edge, ``diff`` (H, W + 1) int16 winding increments and ``bits`` (H, words) the
    flagged columns; ``diff`` and ``bits`` must be zero on entry and are left so.
    """
    M = (
        Rv[0, 0], Rv[0, 1], Rv[0, 2], Rv[1, 0], Rv[1, 1], Rv[1, 2], Rv[2, 0], Rv[2, 1], Rv[2, 2],
        Tv[0], Tv[1], Tv[2], fc[0], fc[1], cc[0], cc[1], alpha, kc[0], kc[1], kc[2], kc[3], kc[4],
    )  # fmt: skip
    n_pts = world.shape[1]
    n_f = faces.shape[0]
    wx = world[0]
    wy = world[1]
    wz = world[2]
    # facing: the camera centre above the face's plane (one vectorisable pass)
    c0 = centre[0]
    c1 = centre[1]
    c2 = centre[2]
    nx = fn[0]
    ny = fn[1]
    nz = fn[2]
    for f in range(n_f):
        front[f] = nx[f] * c0 + ny[f] * c1 + nz[f] * c2 > fd[f]
    # near plane: faces with a vertex at depth <= near are not drawn
    zmin = np.inf
    for p in range(n_pts):
        zmin = min(zmin, M[6] * wx[p] + M[7] * wy[p] + M[8] * wz[p] + M[11])
    if zmin <= near:
        for f in range(n_f):
            for i in range(3):
                q = faces[f, i]
                if M[6] * wx[q] + M[7] * wy[q] + M[8] * wz[q] + M[11] <= near:
                    front[f] = 0
    if upto < 3:
        return 0, 0
    # every vertex projected (a vectorisable pass; cheaper than picking the contour's)
    for p in range(n_pts):
        pu[p], pv[p] = _project(M, wx[p], wy[p], wz[p])
    # contour edges (faces of different facing), compacted without branches
    nc = 0
    for e in range(edges.shape[0]):
        cidx[nc] = e
        nc += front[edges[e, 2]] != front[edges[e, 3]]
    # scan: each contour edge, oriented as in its front face, adds +1 (running down) or -1
    # (running up) to the winding number from its crossing of each row rightwards; the column
    # of every change is flagged in the row's bit set
    # per contour edge (one branch-free, vectorisable pass): first and last row, the line
    # x = x0 + r * slope and the direction, oriented as in its front face
    hmax = height + 1.0
    for i in range(nc):
        e = cidx[i]
        fwd = front[edges[e, 2]] != 0  # a -> b runs in the front face, else b -> a
        ia = edges[e, 0] if fwd else edges[e, 1]
        ib = edges[e, 1] if fwd else edges[e, 0]
        ua = pu[ia]
        va = pv[ia]
        ub = pu[ib]
        vb = pv[ib]
        lo = min(va, vb)
        hi = max(va, vb)
        # clamped to [-1, H + 1] before the conversion to int (undefined beyond int64): the same
        # rows; an end that is not a number crosses none
        er0[i] = max(_ceil(min(max(lo, -1.0), hmax)), 0) if lo == lo else height
        er1[i] = min(_ceil(max(min(hi, hmax), -1.0)) - 1, height - 1) if hi == hi else -1
        slope = (ub - ua) / (vb - va)  # inf/nan for a horizontal edge, which crosses no row
        eslope[i] = slope
        ex0[i] = ua - va * slope
        if not (abs(ex0[i]) < np.inf and abs(slope) < np.inf):  # projections beyond floats
            er0[i] = height
            er1[i] = -1
        edir[i] = 1 if vb > va else -1
    rmin = height
    rmax = -1
    # crossings right of the image go to column W, the last of ``diff``'s W + 1 (a stretch
    # ends at min(c, W) anyway); W + 1 would be the next row's column 0
    wmax = float(width)
    # flat arrays, unsigned indices (no negative-index wrap-around), the row as a float counter
    dflat = diff.reshape(-1)
    bflat = bits.reshape(-1)
    uw1 = np.uint64(diff.shape[1])
    unb = np.uint64(bits.shape[1])
    u1 = np.uint64(1)
    u6 = np.uint64(6)
    u63 = np.uint64(63)
    for i in range(nc):
        r0 = er0[i]
        r1 = er1[i]
        if r0 > r1:
            continue
        rmin = min(rmin, r0)
        rmax = max(rmax, r1)
        slope = eslope[i]
        x0 = ex0[i]
        d = edir[i]
        ur = np.uint64(r0)
        rf = float(r0)
        for _ in range(r1 - r0 + 1):
            c = np.uint64(max(_ceil(min(max(x0 + rf * slope, -1.0), wmax)), 0))
            dflat[ur * uw1 + c] += d
            bflat[ur * unb + (c >> u6)] |= u1 << (c & u63)
            ur += u1
            rf += 1.0
    # sweep the flagged columns of each row in order: a pixel is covered where the running
    # winding number is positive; spans are summed from the foreground's row prefix sums
    area = 0
    overlap = 0
    for r in range(rmin, rmax + 1):
        dr = diff[r]
        br = bits[r]
        pre = prefix_v[r]
        wind = 0
        start = 0
        for k in range(br.shape[0]):
            word = br[k]
            if word == 0:
                continue
            br[k] = 0
            while word != 0:
                c = (k << 6) + trailing_zeros(word)
                word &= word - np.uint64(1)
                before = wind
                wind += dr[c]
                dr[c] = 0
                if before <= 0 and wind > 0:
                    start = c
                elif before > 0 and wind <= 0:
                    end = min(c, width)
                    if start < end:
                        area += end - start
                        overlap += pre[end] - pre[start]
                        if paint:
                            mask_v[r, start:end] = True
    return area, overlap


@njit(cache=True, nogil=True)
def skinned_kernel(
    poses, frames, offsets, parents, rest, R, T, fc, cc, alpha, kc, centres, width, height, near,
    verts, w_index, w_value, faces, edges, prefix, out, masks, paint, upto, fg_area, fit, per_cam,
    diff, bits,
):  # fmt: skip
    """out (N, V, 2) int64 <- |M|, |M ∧ F| of poses (N, 51); with ``paint`` also masks.

    ``centres`` (V, 3) camera centres (world, mm); ``verts`` (P, 3) rest vertices, ``w_index`` /
    ``w_value`` (P, K) their skin weights; ``faces`` (F, 3) closed, counter-clockwise seen from
    outside; ``edges`` (E, 4) vertex a, vertex b, face f (where a -> b runs), face g.
    ``fg`` (V, H, W) uint8 foreground (zeros when only painting); ``masks`` (N, V, H, W) bool,
    zeroed by the caller (any 4-d array when not painting). ``upto`` < 4 stops after a stage
    (1 FK + skinning, 2 + facing, 3 + projection, contour scan and sweep) for timing; ``out``
    is then zero. ``fg_area``, ``fit``, ``per_cam`` and the return value: as for
    :func:`mocap_gym.rendering._fast_kernels.parts_kernel`. ``diff`` (H, W + 1) int16 and ``bits``
    (H, (W + 64) // 64) uint64: the scan's scratch, zero on entry and left zero (the caller keeps
    them, one pair per thread, so that a call does not clear 0.6 MB at 640×480).
    """
    if not _all_finite(poses):
        return False
    nj = frames.shape[0]
    nv = R.shape[0]
    n_pts = verts.shape[0]
    n_f = faces.shape[0]
    rot = np.empty((nj, 3, 3))
    pos = np.empty((nj, 3))
    m = np.empty((3, 3))
    loc = np.empty((3, 3))
    world = np.empty((3, n_pts))
    fn = np.empty((3, n_f))
    fd = np.empty(n_f)
    pu = np.empty(n_pts)
    pv = np.empty(n_pts)
    front = np.empty(n_f, dtype=np.uint8)
    cidx = np.empty(edges.shape[0] + 1, dtype=np.uint32)
    er0 = np.empty(edges.shape[0], dtype=np.int64)
    er1 = np.empty(edges.shape[0], dtype=np.int64)
    ex0 = np.empty(edges.shape[0])
    eslope = np.empty(edges.shape[0])
    edir = np.empty(edges.shape[0], dtype=np.int64)
    for n in range(poses.shape[0]):
        _fk(poses[n], frames, offsets, parents, rot, pos, m, loc)
        _skin(rot, pos, rest, verts, w_index, w_value, world)
        _face_planes(world, faces, fn, fd)
        for v in range(nv):
            out[n, v, 0] = 0
            out[n, v, 1] = 0
            if upto < 2:
                continue
            area, overlap = _camera_spans(
                world, R[v], T[v], fc[v], cc[v], alpha[v], kc[v], centres[v], width, height,
                near, faces, edges, fn, fd, pu, pv, front, cidx, er0, er1, ex0, eslope, edir, diff,
                bits, prefix[v], masks[n, v] if paint else masks[0, 0], paint, upto,
            )  # fmt: skip
            if upto >= 4:
                out[n, v, 0] = area
                out[n, v, 1] = overlap
    if fit.shape[0] == poses.shape[0]:
        silhouette_into(out, fg_area, fit, per_cam)
    return True
