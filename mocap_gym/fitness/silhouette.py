"""The paper's silhouette fitness (eq. 4–5), batched over candidates and cameras.

For camera v, with M the model silhouette of pose x and F the foreground mask (both binary)::

    f_v(x) = |M ∧ ¬F| / (2|M|) + |F ∧ ¬M| / (2|F|)
    f(x)   = mean over the V cameras of f_v(x)

Both terms follow from three counts: ``|M|``, ``|F|`` and the overlap ``|M ∧ F|``
(``|M ∧ ¬F| = |M| − |M ∧ F|``, ``|F ∧ ¬M| = |F| − |M ∧ F|``). Renderers therefore return counts,
not masks, and ``|F|`` is computed once per frame (:class:`Foreground`).

Edge cases (explicit, tested):

* ``|M| = 0`` (the model projects outside the image or behind the camera) and ``|F| > 0``: the
  first term is taken as 1/2 (every model pixel is "wrong"), so ``f_v = 1``, the worst value;
* ``|F| = 0`` (empty mask) and ``|M| > 0``: the second term is taken as 1/2, so ``f_v = 1``;
* both empty: ``f_v = 0`` (the model agrees with the mask that nothing is seen).

So a term whose denominator is zero counts as 1/2 when the other set is non-empty and 0 when
both are empty; ``f`` is always in [0, 1] and is 0 exactly when ``M = F`` in every camera.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np


class Foreground:
    """One frame's foreground masks, with what every backend needs precomputed once.

    masks: (V, H, W) array, non-zero = foreground. ``area`` (V,) is ``|F_v|``; ``row_prefix``
    (V, H, W + 1) int32 holds per-row prefix sums (``row_prefix[v, y, x]`` = number of foreground
    pixels in row ``y`` left of column ``x``) for span rasterisers, computed on first use.
    """

    def __init__(self, masks: np.ndarray) -> None:
        m = np.asarray(masks)
        if m.ndim != 3 or min(m.shape) == 0:
            raise ValueError(f"foreground masks must have shape (V, H, W), got {m.shape}")
        self.masks = np.ascontiguousarray(m != 0)
        self.masks.setflags(write=False)
        self.area = self.masks.reshape(len(m), -1).sum(1).astype(np.int64)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.masks.shape  # type: ignore[return-value]

    @cached_property
    def u8(self) -> np.ndarray:
        """The masks as contiguous uint8 0/1 (V, H, W)."""
        return self.masks.view(np.uint8)

    @cached_property
    def row_prefix(self) -> np.ndarray:
        v, h, w = self.masks.shape
        out = np.zeros((v, h, w + 1), dtype=np.int32)
        np.cumsum(self.masks, axis=2, dtype=np.int32, out=out[:, :, 1:])
        return out


def fitness_from_counts(
    model_area: np.ndarray, overlap: np.ndarray, fg_area: np.ndarray
) -> np.ndarray:
    """Per-camera fitness f_v (N, V) from counts ``|M|`` (N, V), ``|M ∧ F|`` (N, V), ``|F|`` (V,)."""
    m = np.asarray(model_area, dtype=np.float64)
    o = np.asarray(overlap, dtype=np.float64)
    f = np.broadcast_to(np.asarray(fg_area, dtype=np.float64), m.shape)
    if m.shape != o.shape:
        raise ValueError(f"model_area {m.shape} and overlap {o.shape} must have the same shape")
    if np.any(o > np.minimum(m, f)) or np.any(o < 0):
        raise ValueError("overlap counts must satisfy 0 <= |M ∧ F| <= min(|M|, |F|)")
    m_empty, f_empty = m == 0, f == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = np.where(m_empty, np.where(f_empty, 0.0, 0.5), (m - o) / (2.0 * m))
        t2 = np.where(f_empty, np.where(m_empty, 0.0, 0.5), (f - o) / (2.0 * f))
    return t1 + t2


def naive_fitness(model_masks: np.ndarray, fg_masks: np.ndarray) -> np.ndarray:
    """Reference implementation, pixel by pixel from the masks: (N, V, H, W), (V, H, W) → (N,).

    Written for clarity, not speed; tests compare every backend against it.
    """
    m = np.asarray(model_masks) != 0
    f = np.asarray(fg_masks) != 0
    if m.ndim != 4 or m.shape[1:] != f.shape:
        raise ValueError(f"model masks (N, V, H, W) must match foreground {f.shape}, got {m.shape}")
    n_m = m.sum(axis=(2, 3)).astype(float)
    n_f = f.sum(axis=(1, 2)).astype(float)[None].repeat(len(m), 0)
    m_not_f = (m & ~f[None]).sum(axis=(2, 3))
    f_not_m = (f[None] & ~m).sum(axis=(2, 3))
    per_cam = np.empty_like(n_m)
    for idx in np.ndindex(per_cam.shape):
        a, b = n_m[idx], n_f[idx]
        if a == 0 and b == 0:
            per_cam[idx] = 0.0
        elif a == 0 or b == 0:
            per_cam[idx] = 1.0
        else:
            per_cam[idx] = m_not_f[idx] / (2 * a) + f_not_m[idx] / (2 * b)
    return per_cam.mean(axis=1)
