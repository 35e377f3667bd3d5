"""Track a whole sequence with any optimizer of the zoo, frame after frame (SPEC §4).

Frame 0 starts from the sequence's initial pose, frame t from frame t−1's estimate. In each
frame the optimizer gets a fresh, fixed budget of fitness evaluations over the normalised box
``[-1, 1]^D`` around the start pose; its recommendation (the best candidate for evolutionary
methods, the weighted mean for particle filters) becomes the frame's estimate.

Holistic: all DOF at once. Hierarchical: ``hierarchy`` gives the steps (the paper's six by
default, or any others as data: ``((name, (joint, ...)), ...)``), run in order with the budget
split evenly by :class:`optimizers.hierarchical.Hierarchical` (``optimizers.make(...,
hierarchy=blocks)``).

Seeding: one integer seed reproduces the whole track; frame t's generator is
``default_rng(SeedSequence(seed, spawn_key=(t,)))``, so results don't depend on how frames are
scheduled.

A track that diverges (the error stays above ``divergence_mm`` for ``divergence_frames``
frames in a row) is *reported* in :attr:`TrackResult.diverged_at`; tracking goes on.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mocap_gym.body.layouts import PAPER_HIERARCHY
from mocap_gym.datasets.sequence import Sequence
from mocap_gym.envs.problem import Tracking

Hierarchy = tuple[tuple[str, tuple[str, ...]], ...]


def frame_rng(seed: int, frame: int) -> np.random.Generator:
    """The generator of frame ``frame`` of a run seeded ``seed`` (independent of scheduling)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(frame),)))


@dataclass
class TrackResult:
    """Per-frame results of one track. Arrays are (T,) over the tracked frames."""

    sequence: str
    optimizer: str
    options: dict
    layout: str
    budget: int
    seed: int
    hierarchical: bool
    frames: np.ndarray
    error_mm: np.ndarray  # eq. 20 per frame, NaN where the ground truth is invalid
    fitness: np.ndarray  # fitness of the estimate
    best_fitness: np.ndarray  # best fitness evaluated in the frame
    evaluations: np.ndarray
    wall_s: np.ndarray
    poses: np.ndarray  # (T, 51) estimates
    diverged_at: int | None = None
    meta: dict = field(default_factory=dict)

    @property
    def mean_error_mm(self) -> float:
        e = self.error_mm[np.isfinite(self.error_mm)]
        return float(e.mean()) if e.size else float("nan")

    def to_frame(self):
        """A pandas DataFrame, one row per frame."""
        import pandas as pd

        return pd.DataFrame(
            {
                "sequence": self.sequence,
                "algorithm": self.optimizer,
                "layout": self.layout,
                "budget": self.budget,
                "seed": self.seed,
                "frame": self.frames,
                "error_mm": self.error_mm,
                "fitness": self.fitness,
                "best_fitness": self.best_fitness,
                "evaluations": self.evaluations,
                "wall_s": self.wall_s,
            }
        )

    def summary(self) -> str:
        div = "" if self.diverged_at is None else f", DIVERGED at frame {self.diverged_at}"
        return (
            f"{self.optimizer} on {self.sequence} ({self.layout} DOF, {self.budget} evals/frame, "
            f"seed {self.seed}): mean error {self.mean_error_mm:.1f} mm over "
            f"{int(np.isfinite(self.error_mm).sum())} frames, "
            f"{self.wall_s.sum():.1f} s{div}"
        )


#: Options the mocap problem gives a zoo optimizer unless the caller sets them: the paper's
#: settings where they differ from the generic zoo defaults (expressed in box half-widths, i.e.
#: in units of the search radius). CMA-ES: "the step size or standard deviation (search radius)
#: has been the only parameter value provided" (paper §5.2), σ(0) = 0.5 rad = 1 search radius.
PAPER_OPTIONS: dict[str, dict[str, Any]] = {"cmaes": {"sigma0": 1.0}}


def make_frame_optimizer(
    name: str,
    dim: int,
    budget: int,
    rng: np.random.Generator,
    options: dict | None = None,
    blocks: list[np.ndarray] | None = None,
    start_fitness: float | None = None,
):
    """An optimizer of the zoo on ``[-1, 1]^dim`` starting at 0 (the start pose).

    With ``blocks`` the optimizer is wrapped hierarchically (H-X); ``start_fitness``, the start
    pose's fitness, then lets it keep a step only if it does not worsen the frame's best
    (SPEC §4), the first step included. :data:`PAPER_OPTIONS` fill in
    the options the caller leaves unset.
    """
    import optimizers

    opts = {**PAPER_OPTIONS.get(name, {}), **(options or {})}
    lower, upper = -np.ones(dim), np.ones(dim)
    return optimizers.make(
        name,
        lower=lower,
        upper=upper,
        budget=budget,
        rng=rng,
        x0=np.zeros(dim),
        hierarchy=blocks,
        **({"f0": start_fitness} if blocks is not None and start_fitness is not None else {}),
        **opts,
    )


def track(
    sequence: Sequence | Tracking,
    optimizer: str,
    options: dict[str, Any] | None = None,
    *,
    layout: str = "39",
    budget: int = 500,
    hierarchy: Hierarchy | str | None = None,
    seed: int = 0,
    backend: str = "fast",
    resolution: tuple[int, int] | None = None,
    model_subject: str = "sequence",
    frames: range | slice | None = None,
    divergence_mm: float = 250.0,
    divergence_frames: int = 5,
    progress: bool = False,
    blas_threads: int | None = 1,
) -> TrackResult:
    """Track ``sequence`` with the zoo optimizer ``optimizer`` (a registry name, e.g. ``"cmaes"``).

    ``hierarchy``: None (holistic), ``"paper"`` (the 6 steps of SPEC §4) or steps as data; the
    name ``"h-<name>"`` is short for ``<name>`` with ``hierarchy="paper"``. ``"psapf"`` takes its
    partitions from the hierarchy (the paper's six steps unless given) when its ``partitions``
    option is not set. The
    other arguments are those of :class:`mocap_gym.envs.problem.Tracking`. ``blas_threads``
    limits BLAS threads while tracking (1 by default: the optimizers' matrices are tiny, e.g.
    CMA-ES's 39×39 eigendecomposition, where threads cost up to 30× on a busy machine); None
    leaves BLAS alone. Returns a :class:`TrackResult`.
    """
    from threadpoolctl import threadpool_limits

    limit = (
        contextlib.nullcontext()
        if blas_threads is None
        else threadpool_limits(limits=int(blas_threads), user_api="blas")
    )
    with limit:
        return _track(
            sequence, optimizer, options, layout=layout, budget=budget, hierarchy=hierarchy,
            seed=seed, backend=backend, resolution=resolution, model_subject=model_subject,
            frames=frames, divergence_mm=divergence_mm, divergence_frames=divergence_frames,
            progress=progress,
        )  # fmt: skip


def _track(
    sequence,
    optimizer,
    options,
    *,
    layout,
    budget,
    hierarchy,
    seed,
    backend,
    resolution,
    model_subject,
    frames,
    divergence_mm,
    divergence_frames,
    progress,
) -> TrackResult:
    if isinstance(sequence, Tracking):
        tracking = sequence
    else:
        tracking = Tracking(
            sequence,
            layout=layout,
            backend=backend,
            resolution=resolution,
            model_subject=model_subject,
        )
    seq = tracking.sequence
    budget = int(budget)
    if budget < 1:
        raise ValueError(f"budget must be >= 1, got {budget}")
    if hierarchy == "paper":
        hierarchy = PAPER_HIERARCHY
    elif isinstance(hierarchy, str):
        raise ValueError(f"hierarchy must be None, 'paper' or steps as data, got {hierarchy!r}")
    if optimizer.startswith("h-"):
        if hierarchy is not None:
            raise ValueError(f"{optimizer!r} is already hierarchical; do not pass hierarchy too")
        optimizer, hierarchy = optimizer[2:], PAPER_HIERARCHY
    blocks = tracking.layout.blocks(hierarchy) if hierarchy is not None else None
    options = dict(options or {})
    if optimizer == "psapf" and "partitions" not in options:
        # PSAPF partitions the search space like the hierarchy (Bandouch et al.; SPEC §6)
        options["partitions"] = [
            b.tolist() for b in tracking.layout.blocks(hierarchy or PAPER_HIERARCHY)
        ]
        if blocks is not None:
            blocks = None  # PSAPF is hierarchical by itself
    idx = frame_indices(len(seq), frames)
    if idx.size == 0:
        raise ValueError("no frames to track")
    if np.any(np.diff(idx) != 1):
        raise ValueError("frames must be consecutive: each frame starts from the previous estimate")
    # validate the optimizer and its options before the first frame
    make_frame_optimizer(
        optimizer, tracking.layout.dim, budget, frame_rng(seed, 0), options, blocks
    )

    n = idx.size
    out = {k: np.full(n, np.nan) for k in ("error", "fitness", "best", "wall")}
    evals = np.zeros(n, dtype=np.int64)
    poses = np.zeros((n, 51))
    estimate = start_pose(seq, int(idx[0]))
    diverged_at, bad_run = None, 0
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n, desc=f"{optimizer} {seq.name}", unit="frame", leave=False)
    for i, t in enumerate(idx):
        t0 = time.perf_counter()
        problem = tracking.problem(int(t), estimate, budget)
        opt = make_frame_optimizer(
            optimizer, tracking.layout.dim, budget, frame_rng(seed, int(t)), options, blocks,
            start_fitness=problem.start_fitness,
        )  # fmt: skip
        while problem.remaining > 0 and not opt.stop():
            x = opt.ask()
            opt.tell(x, problem.evaluate(x))
        x_est = np.clip(np.asarray(opt.recommend(), dtype=np.float64), -1.0, 1.0)
        estimate = problem.to_full(x_est[None])[0]
        out["wall"][i] = time.perf_counter() - t0
        out["fitness"][i] = problem.fitness_of(estimate[None])[0]  # diagnostic, outside the budget
        out["best"][i] = problem.best_fitness
        out["error"][i] = problem.error_mm(estimate)
        evals[i] = problem.evaluations
        poses[i] = estimate
        if out["error"][i] > divergence_mm:
            bad_run += 1
            if bad_run >= divergence_frames and diverged_at is None:
                diverged_at = int(idx[i - divergence_frames + 1])
        else:
            bad_run = 0
        if bar is not None:
            bar.set_postfix(err=f"{out['error'][i]:.0f}mm")
            bar.update()
    if bar is not None:
        bar.close()
    return TrackResult(
        sequence=seq.name,
        optimizer=optimizer if blocks is None else f"h-{optimizer}",
        options={k: v for k, v in options.items() if k != "partitions"},
        layout=tracking.layout.name,
        budget=budget,
        seed=int(seed),
        hierarchical=blocks is not None,
        frames=idx,
        error_mm=out["error"],
        fitness=out["fitness"],
        best_fitness=out["best"],
        evaluations=evals,
        wall_s=out["wall"],
        poses=poses,
        diverged_at=diverged_at,
        meta={"backend": tracking.renderer.name, "resolution": tracking.resolution},
    )


def start_pose(sequence: Sequence, first_frame: int = 0) -> np.ndarray:
    """The (51,) pose a track whose first frame is ``first_frame`` starts from: the sequence's
    initial pose for frame 0 (or without ground-truth poses), else the previous frame's truth."""
    if first_frame == 0 or sequence.poses is None:
        return np.asarray(sequence.initial_pose, dtype=np.float64).copy()
    return np.asarray(sequence.poses[first_frame - 1], dtype=np.float64).copy()


def frame_indices(n: int, frames: range | slice | None) -> np.ndarray:
    """The frame indices that ``frames`` (None: all, a slice or a range) picks of ``n``."""
    if frames is None:
        return np.arange(n)
    if isinstance(frames, slice):
        return np.arange(n)[frames]
    return np.asarray(list(frames), dtype=int)


def hold_baseline(
    sequence: Sequence | Tracking, layout: str = "39", frames: range | slice | None = None
) -> np.ndarray:
    """Per-frame error (mm, eq. 20) of *not tracking*: holding the start pose on every frame.

    The start pose is the one :func:`track` would start from over ``frames`` (all frames by
    default: the initial pose). The floor any tracker must beat to have tracked anything; on
    short or near-static sequences it is low, and a tracker whose fitness optimum is not at the
    true pose (mask noise, model/subject mismatch) can do worse. Returns one value per frame of
    ``frames``, NaN where the truth is invalid.
    """
    tracking = sequence if isinstance(sequence, Tracking) else Tracking(sequence, layout=layout)
    seq = tracking.sequence
    idx = frame_indices(len(seq), frames)
    if idx.size == 0:
        return np.zeros(0)
    held = start_pose(seq, int(idx[0]))
    return np.array([tracking.error_mm(held, int(t)) for t in idx])
