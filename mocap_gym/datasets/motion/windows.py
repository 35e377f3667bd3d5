"""Where in a clip the action happens: windows of maximal joint motion energy.

The motion energy of frame step t is the mean over joints of the squared joint speed,

    e(t) = 1/J · Σ_j || x_j(t+1) − x_j(t) ||²        (mm² per frame², x: joint positions, mm)

(root translation included, so a walk's energy is mostly its speed). A window of n frames
starting at s scores E(s) = Σ_{t=s}^{s+n−2} e(t), the energy of its n − 1 steps.
:func:`energy_windows` picks k windows greedily: the first is the argmax of E; each next one is
the argmax among the starts at least ``gap`` frames from every start already chosen (``gap`` =
n/2 by default, shrunk, halving, while no start is far enough), so different subjects perform
different, partly overlapping stretches of the clip, as HumanEva's subjects perform their own
trials. Nothing is hand-picked: the windows follow from the clip and n.
"""

from __future__ import annotations

import numpy as np

__all__ = ["energy_windows", "motion_energy", "next_window", "window_scores"]


def motion_energy(joints: np.ndarray) -> np.ndarray:
    """joints (T, J, 3) mm → e (T − 1,) mm²/frame²: mean squared joint speed per step."""
    x = np.asarray(joints, np.float64)
    if x.ndim != 3 or x.shape[-1] != 3 or len(x) < 2:
        raise ValueError(f"joints must be (T >= 2, J, 3) positions, got shape {x.shape}")
    return (np.diff(x, axis=0) ** 2).sum(-1).mean(-1)


def window_scores(energy: np.ndarray, n: int) -> np.ndarray:
    """E(s) for s = 0..T − n: the energy of each window of n frames (T = len(energy) + 1)."""
    e = np.asarray(energy, np.float64)
    T = len(e) + 1
    if not 2 <= n <= T:
        raise ValueError(f"a window needs 2 <= n <= {T} frames (the clip's length), got {n}")
    c = np.concatenate([[0.0], np.cumsum(e)])
    return c[n - 1 :] - c[: T - n + 1]


def next_window(energy: np.ndarray, n: int, chosen: list[int], gap: int | None = None) -> int:
    """The start of maximal window energy at least ``gap`` (default n/2; halved while no start
    is that far) from every start in ``chosen``. Ties go to the earliest start."""
    score = window_scores(energy, n)
    starts = np.arange(len(score))
    g = n // 2 if gap is None else int(gap)
    while True:
        ok = np.ones(len(starts), bool)
        for s in chosen:
            ok &= np.abs(starts - s) >= g
        if ok.any() or g == 0:
            return int(starts[ok][np.argmax(score[ok])])
        g //= 2


def energy_windows(energy: np.ndarray, n: int, k: int, gap: int | None = None) -> list[int]:
    """Starts of k windows of n frames chosen greedily by :func:`next_window` in one clip.

    ``energy``: (T − 1,) per-step energy (:func:`motion_energy`). Returns k starts in
    [0, T − n], the first of maximal energy. ValueError when n > T or k < 1.
    """
    if k < 1:
        raise ValueError(f"k must be >= 1 windows, got {k}")
    chosen: list[int] = []
    for _ in range(k):
        chosen.append(next_window(energy, n, chosen, gap))
    return chosen
