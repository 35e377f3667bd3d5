"""The paper's silhouette fitness (eq. 4–5), batched over candidates and cameras.

For camera v, with M the model silhouette of pose x and F the foreground mask (both binary)::

    f_v(x) = |M ∧ ¬F| / (2|M|) + |F ∧ ¬M| / (2|F|)
    f(x)   = mean over the V cameras of f_v(x)

Both terms follow from three counts: ``|M|``, ``|F|`` and the overlap ``|M ∧ F|``
(``|M ∧ ¬F| = |M| − |M ∧ F|``, ``|F ∧ ¬M| = |F| − |M ∧ F|``). Renderers therefore return counts,
not masks, and ``|F|`` is computed once per frame
(:class:`mocap_gym.rendering.foreground.Foreground`).

This module is the one place where counts become a fitness: :func:`fitness_from_counts`, by
name (:data:`FITNESS`):

* ``"silhouette"`` (the default): eq. 4–5 above, per camera;
* ``"xor"``: the differing pixels over the image area, per camera,
  ``(|M ∧ ¬F| + |F ∧ ¬M|) / (W·H)``, the variant of the authors' code (mean over views, like
  eq. 5). In [0, 1], 0 exactly when ``M = F``; it needs ``image_area = W·H``.

Edge cases (explicit, tested):

* ``|M| = 0`` (the model projects outside the image or behind the camera) and ``|F| > 0``: the
  first term is taken as 1/2 (every model pixel is "wrong"), so ``f_v = 1``, the worst value;
* ``|F| = 0`` (empty mask) and ``|M| > 0``: the second term is taken as 1/2, so ``f_v = 1``;
* both empty: ``f_v = 0`` (the model agrees with the mask that nothing is seen).

So a term whose denominator is zero counts as 1/2 when the other set is non-empty and 0 when
both are empty; ``f`` is always in [0, 1] and is 0 exactly when ``M = F`` in every camera.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["FITNESS", "candidate_fitness", "fitness_from_counts", "naive_fitness"]


def _silhouette(m: np.ndarray, o: np.ndarray, f: np.ndarray, image_area: Any) -> np.ndarray:
    """Eq. 4 per camera, with the edge cases of the module docstring."""
    m_empty, f_empty = m == 0, f == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = np.where(m_empty, np.where(f_empty, 0.0, 0.5), (m - o) / (2.0 * m))
        t2 = np.where(f_empty, np.where(m_empty, 0.0, 0.5), (f - o) / (2.0 * f))
    return t1 + t2


def _xor(m: np.ndarray, o: np.ndarray, f: np.ndarray, image_area: Any) -> np.ndarray:
    """Differing pixels over the image area per camera: (|M ∧ ¬F| + |F ∧ ¬M|) / (W·H)."""
    area = np.asarray(image_area, dtype=np.float64) if image_area is not None else None
    if area is None or area.ndim > 1 or not np.all(np.isfinite(area)) or np.any(area <= 0):
        raise ValueError(
            f"fitness 'xor' needs image_area = W*H (a positive number, or one per camera), "
            f"got {image_area!r}"
        )
    if np.any(m > area) or np.any(f > area):
        raise ValueError("counts |M| and |F| must not exceed image_area")
    return ((m - o) + (f - o)) / area


#: Fitness name -> per-camera function of (|M|, |M ∧ F|, |F|, image_area) as float arrays.
FITNESS: dict[str, Callable[..., np.ndarray]] = {"silhouette": _silhouette, "xor": _xor}


def fitness_from_counts(
    model_area: np.ndarray,
    overlap: np.ndarray,
    fg_area: np.ndarray,
    *,
    kind: str = "silhouette",
    image_area: float | np.ndarray | None = None,
) -> np.ndarray:
    """Per-camera fitness f_v (N, V) from counts ``|M|`` (N, V), ``|M ∧ F|`` (N, V), ``|F|`` (V,).

    ``kind``: a name in :data:`FITNESS` (``"silhouette"``, eq. 4; ``"xor"``, differing pixels
    over ``image_area`` = W·H, a number or one per camera (V,), required for it). The fitness of
    a candidate is the mean over cameras (eq. 5): ``fitness_from_counts(...).mean(axis=1)``.
    """
    if kind not in FITNESS:
        raise ValueError(f"unknown fitness kind {kind!r}; valid kinds: {list(FITNESS)}")
    m = np.asarray(model_area, dtype=np.float64)
    o = np.asarray(overlap, dtype=np.float64)
    f = np.broadcast_to(np.asarray(fg_area, dtype=np.float64), m.shape)
    if m.shape != o.shape:
        raise ValueError(f"model_area {m.shape} and overlap {o.shape} must have the same shape")
    if np.any(o > np.minimum(m, f)) or np.any(o < 0):
        raise ValueError("overlap counts must satisfy 0 <= |M ∧ F| <= min(|M|, |F|)")
    return FITNESS[kind](m, o, f, image_area)


def candidate_fitness(
    counts: np.ndarray,
    fg_area: np.ndarray,
    *,
    kind: str = "silhouette",
    image_area: float | np.ndarray | None = None,
) -> np.ndarray:
    """The fitness (N,) of each candidate: eq. 4 per camera, averaged over the cameras (eq. 5).

    ``counts`` (N, V, 2) are a renderer's ``|M|`` and ``|M ∧ F|`` per candidate and camera,
    ``fg_area`` (V,) the frame's ``|F|``; ``kind`` and ``image_area`` as in
    :func:`fitness_from_counts`. The compiled twin inside the fast backend's kernel is
    :func:`mocap_gym.fitness._kernels.silhouette_into` (the same float operations).
    """
    c = np.asarray(counts)
    if c.ndim != 3 or c.shape[2] != 2:
        raise ValueError(f"counts must have shape (N, V, 2), got {c.shape}")
    return fitness_from_counts(
        c[..., 0], c[..., 1], fg_area, kind=kind, image_area=image_area
    ).mean(axis=1)


def naive_fitness(
    model_masks: np.ndarray, fg_masks: np.ndarray, kind: str = "silhouette"
) -> np.ndarray:
    """Reference implementation, pixel by pixel from the masks: (N, V, H, W), (V, H, W) → (N,).

    Written for clarity, not speed; tests compare every backend and :func:`fitness_from_counts`
    against it. ``kind``: ``"silhouette"`` (eq. 4–5) or ``"xor"`` (differing pixels / (W·H)).
    """
    if kind not in FITNESS:
        raise ValueError(f"unknown fitness kind {kind!r}; valid kinds: {list(FITNESS)}")
    m = np.asarray(model_masks) != 0
    f = np.asarray(fg_masks) != 0
    if m.ndim != 4 or m.shape[1:] != f.shape:
        raise ValueError(f"model masks (N, V, H, W) must match foreground {f.shape}, got {m.shape}")
    n_m = m.sum(axis=(2, 3)).astype(float)
    n_f = f.sum(axis=(1, 2)).astype(float)[None].repeat(len(m), 0)
    m_not_f = (m & ~f[None]).sum(axis=(2, 3))
    f_not_m = (f[None] & ~m).sum(axis=(2, 3))
    if kind == "xor":
        return ((m ^ f[None]).sum(axis=(2, 3)) / (m.shape[2] * m.shape[3])).mean(axis=1)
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
