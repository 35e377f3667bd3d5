"""The compiled twin of eq. 4–5 (:mod:`mocap_gym.fitness.silhouette`), for kernels that count.

The fast backend's kernels (:mod:`mocap_gym.rendering._fast_kernels`,
:mod:`mocap_gym.rendering._skinned_kernels`) call :func:`silhouette_into` on the counts they
have just made, inside the same compiled call, so that a batch's fitness costs no Python.
"""

from __future__ import annotations

from numba import njit

__all__ = ["silhouette_into"]


@njit(cache=True, nogil=True)
def silhouette_into(counts, fg_area, fit, per_cam):
    """Eq. 4 per camera into ``per_cam`` (N, V) and eq. 5 into ``fit`` (N,), from counts (N, V, 2).

    The same float operations, in the same order, as
    :func:`mocap_gym.fitness.candidate_fitness` (``kind="silhouette"``),
    so the values are bit-identical: ``(m - o) / (2 m) + (f - o) / (2 f)`` in float64, a term
    with a zero denominator 1/2 or 0 (:mod:`mocap_gym.fitness.silhouette`), and numpy's mean over
    fewer than 8 cameras, ``(((0 + f_0) + f_1) + ...) / V``. With 8 cameras or more numpy sums
    pairwise: ``fit`` is then left alone and the caller takes ``per_cam.mean(axis=1)``.
    """
    nv = counts.shape[1]
    for i in range(counts.shape[0]):
        acc = 0.0
        for v in range(nv):
            m = float(counts[i, v, 0])
            o = float(counts[i, v, 1])
            f = float(fg_area[v])
            t1 = (0.0 if f == 0.0 else 0.5) if m == 0.0 else (m - o) / (2.0 * m)
            t2 = (0.0 if m == 0.0 else 0.5) if f == 0.0 else (f - o) / (2.0 * f)
            pc = t1 + t2
            per_cam[i, v] = pc
            acc += pc
        if nv < 8:
            fit[i] = acc / nv
