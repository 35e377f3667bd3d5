"""Small rotation helpers shared by the motion modules (batched, numpy)."""

from __future__ import annotations

import numpy as np

from mocap_gym.body.skeleton import euler_zyx, matrix_to_euler_zyx


def _unit(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), eps)


def axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: unit axes (..., 3), angles (...,) rad → (..., 3, 3)."""
    a = _unit(np.asarray(axis, dtype=np.float64))
    th = np.asarray(angle, dtype=np.float64)[..., None, None]
    k = np.zeros((*a.shape[:-1], 3, 3))
    k[..., 0, 1], k[..., 0, 2] = -a[..., 2], a[..., 1]
    k[..., 1, 0], k[..., 1, 2] = a[..., 2], -a[..., 0]
    k[..., 2, 0], k[..., 2, 1] = -a[..., 1], a[..., 0]
    return np.eye(3) + np.sin(th) * k + (1.0 - np.cos(th)) * (k @ k)


def shortest_arc(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction ``u`` to ``v``: (..., 3) each → (..., 3, 3).

    Antiparallel inputs turn by π about an axis perpendicular to ``u``.
    """
    u, v = _unit(np.asarray(u, float)), _unit(np.asarray(v, float))
    u, v = np.broadcast_arrays(u, v)
    axis = np.cross(u, v)
    s = np.linalg.norm(axis, axis=-1)
    c = np.clip(np.einsum("...a,...a->...", u, v), -1.0, 1.0)
    # perpendicular fallback for antiparallel vectors
    alt = np.cross(u, np.array([1.0, 0.0, 0.0]))
    small = np.linalg.norm(alt, axis=-1) < 1e-6
    alt[small] = np.cross(u[small], np.array([0.0, 1.0, 0.0]))
    axis = np.where((s < 1e-9)[..., None], alt, axis)
    return axis_angle(axis, np.arctan2(s, c))


def triad(u1: np.ndarray, u2: np.ndarray, v1: np.ndarray, v2: np.ndarray) -> np.ndarray:
    """Rotation R with R·u1 = v1 exactly and R·u2 as close to v2 as possible (..., 3, 3)."""

    def frame(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        x = _unit(a)
        z = _unit(np.cross(x, b))
        return np.stack([x, np.cross(z, x), z], axis=-1)

    return frame(v1, v2) @ np.swapaxes(frame(u1, u2), -1, -2)


def kabsch(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Best rotation R minimising Σ|R·p_i − q_i|²: p, q (..., N, 3) → (..., 3, 3)."""
    h = np.swapaxes(p, -1, -2) @ q
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)))
    diag = np.ones((*d.shape, 3))
    diag[..., 2] = d
    return np.swapaxes(vt, -1, -2) @ (diag[..., :, None] * np.swapaxes(u, -1, -2))


def continuous_euler(angles: np.ndarray) -> np.ndarray:
    """Make ZYX Euler angles continuous over time.

    angles: (T, ..., 3) (rx, ry, rz) rad, each frame any valid triple. Frame by frame, picks the
    equivalent triple ((rx, ry, rz) or (rx+π, π−ry, rz+π), each shifted by multiples of 2π)
    nearest to the previous frame's, so neither 2π wraps nor Euler branch switches show as
    jumps. Frame 0 is kept as given. Returns a new array.
    """
    a = np.array(angles, dtype=np.float64, copy=True)
    flat = a.reshape(a.shape[0], -1, 3)
    for t in range(1, flat.shape[0]):
        prev = flat[t - 1]
        cur = flat[t]
        alt = np.stack([cur[:, 0] + np.pi, np.pi - cur[:, 1], cur[:, 2] + np.pi], axis=-1)
        best = None
        for cand in (cur, alt):
            c = cand - 2 * np.pi * np.round((cand - prev) / (2 * np.pi))
            d = np.linalg.norm(c - prev, axis=-1)
            if best is None:
                best, bd = c, d
            else:
                take = d < bd - 1e-12
                best = np.where(take[:, None], c, best)
        flat[t] = best
    return a


def relative_to_euler(frames: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Angles (…, 3) of the local rotations (…, J, 3, 3) expressed in the joint frames (J, 3, 3):
    ``matrix_to_euler_zyx(Cᵀ·L·C)``."""
    return matrix_to_euler_zyx(np.einsum("jba,...jbc,jcd->...jad", frames, local, frames))


def euler_to_local(frames: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Inverse of :func:`relative_to_euler`: ``C·Rzyx·Cᵀ``."""
    return np.einsum("jab,...jbc,jdc->...jad", frames, euler_zyx(angles), frames)


def rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geodesic angle (rad) between rotation matrices a and b (..., 3, 3)."""
    tr = np.einsum("...ab,...ab->...", a, b)
    return np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))


def despike_rotations(
    rots: np.ndarray, fps: float, max_speed: float = 40.0, max_gap_s: float = 0.1
) -> tuple[np.ndarray, np.ndarray]:
    """Replace glitches in rotation tracks by slerp between the good frames around them.

    rots: (T, J, 3, 3). A frame of a track is *bad* when reaching it from the last good frame
    needs an angular speed above ``max_speed`` rad/s (40 rad/s ≈ 2,300°/s is beyond human
    segments, including punches); after ``max_gap_s`` seconds of bad frames the track is taken to
    have really moved and the frame is accepted. Frame 0 is trusted. Returns the repaired copy and
    a (T, J) bool mask of the frames replaced.
    """
    from scipy.spatial.transform import Rotation, Slerp

    t, nj = rots.shape[:2]
    out = rots.copy()
    bad = np.zeros((t, nj), dtype=bool)
    max_gap = max(1, round(max_gap_s * fps))
    step = max_speed / fps
    for j in range(nj):
        last = 0
        for k in range(1, t):
            gap = k - last
            if rotation_angle(rots[k, j], rots[last, j]) <= step * gap or gap > max_gap:
                last = k
            else:
                bad[k, j] = True
        if bad[:, j].any():
            good = np.flatnonzero(~bad[:, j])
            keys = Rotation.from_matrix(rots[good, j])
            idx = np.flatnonzero(bad[:, j])
            inner = idx[idx < good[-1]]
            if inner.size:
                out[inner, j] = Slerp(good, keys)(inner).as_matrix()
            out[idx[idx > good[-1]], j] = rots[good[-1], j]
    return out, bad
