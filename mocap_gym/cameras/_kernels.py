"""Compiled (numba) twin of the camera model: Bouguet's distortion and the rig projection.

:func:`distort_normalised` is the one compiled copy of the equations of
:func:`mocap_gym.cameras.camera.distort_project` (numpy, the reference; tests/test_cameras.py
holds them equal). :func:`project_rig_kernel` uses it, fused into one pass over the points so
that small batches do not pay numpy's per-operation overhead and large ones make no
temporaries; the fast silhouette backend (:mod:`mocap_gym.rendering._fast_kernels`) inlines it
as well.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray


@numba.njit(cache=True, nogil=True, inline="always")
def distort_normalised(x, y, fx, fy, cx, cy, alpha, k1, k2, p1, p2, k3):  # pragma: no cover
    """Pixel ``(u, v)`` of normalised camera coordinates ``(x, y) = (X/Z, Y/Z)``.

    Bouguet's model with ``kc = [k1, k2, p1, p2, k3]``, focal ``(fx, fy)``, principal point
    ``(cx, cy)`` and skew ``alpha`` (the equations of :mod:`mocap_gym.cameras.camera`).
    """
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xy2 = 2.0 * x * y
    xd = x * radial + p1 * xy2 + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + p2 * xy2
    return fx * (xd + alpha * yd) + cx, fy * yd + cy


@numba.njit(cache=True, nogil=True, error_model="numpy")
def distort_kernel(x, y, fc, cc, alpha_c, kc, u, v):  # pragma: no cover - compiled
    """``(u, v)`` (P,) <- :func:`distort_normalised` of ``(x, y)`` (P,) for one camera (tests)."""
    for p in range(x.shape[0]):
        u[p], v[p] = distort_normalised(
            x[p], y[p], fc[0], fc[1], cc[0], cc[1], alpha_c, kc[0], kc[1], kc[2], kc[3], kc[4]
        )


@numba.njit(cache=True, nogil=True, error_model="numpy")
def project_rig_kernel(
    pts: NDArray[np.floating],
    R: NDArray[np.floating],
    T: NDArray[np.floating],
    fc: NDArray[np.floating],
    cc: NDArray[np.floating],
    alpha_c: NDArray[np.floating],
    kc: NDArray[np.floating],
    uv: NDArray[np.floating],
    depth: NDArray[np.floating],
) -> None:  # pragma: no cover - compiled
    """``pts`` (B, P, 3) mm -> ``uv`` (B, V, P, 2) px and ``depth`` (B, V, P) mm, in place.

    ``R`` (V, 3, 3), ``T`` (V, 3), ``fc``/``cc`` (V, 2), ``alpha_c`` (V,), ``kc`` (V, 5).
    """
    B, P = pts.shape[0], pts.shape[1]
    V = R.shape[0]
    for b in range(B):
        for v in range(V):
            r00, r01, r02 = R[v, 0, 0], R[v, 0, 1], R[v, 0, 2]
            r10, r11, r12 = R[v, 1, 0], R[v, 1, 1], R[v, 1, 2]
            r20, r21, r22 = R[v, 2, 0], R[v, 2, 1], R[v, 2, 2]
            t0, t1, t2 = T[v, 0], T[v, 1], T[v, 2]
            fx, fy, cx, cy, al = fc[v, 0], fc[v, 1], cc[v, 0], cc[v, 1], alpha_c[v]
            k1, k2, p1, p2, k3 = kc[v, 0], kc[v, 1], kc[v, 2], kc[v, 3], kc[v, 4]
            for p in range(P):
                X, Y, Z = pts[b, p, 0], pts[b, p, 1], pts[b, p, 2]
                xc = r00 * X + r01 * Y + r02 * Z + t0
                yc = r10 * X + r11 * Y + r12 * Z + t1
                zc = r20 * X + r21 * Y + r22 * Z + t2
                uv[b, v, p, 0], uv[b, v, p, 1] = distort_normalised(
                    xc / zc, yc / zc, fx, fy, cx, cy, al, k1, k2, p1, p2, k3
                )
                depth[b, v, p] = zc
