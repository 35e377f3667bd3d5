"""Track a whole sequence with any optimizer of the zoo, frame after frame (paper §3.3).

Frame 0 starts from the sequence's initial pose, frame t from frame t−1's estimate (or a
prediction from the last two, if the protocol says so). In each frame the optimizer gets a fixed
budget of fitness evaluations over the normalised box ``[-1, 1]^D`` around the start pose; how
it starts, what it may do at the box's walls, what becomes the frame's estimate and what carries
over to the next frame is the run's :class:`~mocap_gym.problem.Protocol`
(:class:`~mocap_gym.problem.FrameSolver` applies it).

Holistic: all DOF at once. Hierarchical: ``hierarchy`` gives the steps (the paper's six by
default, or any others as data: ``((name, (joint, ...)), ...)``), run in order by
:class:`optimizers.Hierarchical`.

Seeding: one integer seed reproduces the whole track; frame t's generator is
``default_rng(SeedSequence(seed, spawn_key=(t,)))``, so results don't depend on how frames are
scheduled.

A track that diverges (the error stays above ``divergence_mm`` for ``divergence_frames``
frames in a row) is *reported* in :attr:`TrackResult.diverged_at`; tracking goes on.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mocap_gym.body.layouts import get_layout
from mocap_gym.datasets.sequence import Sequence
from mocap_gym.problem import (
    FrameSolver,
    Hierarchy,
    Protocol,
    SequenceProblem,
    frame_indices,
    frame_rng,
    resolve_protocol,
    sequence_problem,
    start_pose,
)

__all__ = ["TrackResult", "hold_baseline", "track"]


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
    protocol: str = "paper"
    start_kept: np.ndarray | None = None  # (T,) bool: elitism kept the start pose
    traces: list | None = None  # per frame (fitness, error_mm) of every evaluation (record=True)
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
                "protocol": self.protocol,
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
            f"protocol {self.protocol}, seed {self.seed}): mean error {self.mean_error_mm:.1f} mm over "
            f"{int(np.isfinite(self.error_mm).sum())} frames, "
            f"{self.wall_s.sum():.1f} s{div}"
        )


def track(
    sequence: Sequence | SequenceProblem,
    optimizer: str,
    options: dict[str, Any] | None = None,
    *,
    protocol: str | Protocol | None = None,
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
    record: bool = False,
) -> TrackResult:
    """Track ``sequence`` with the zoo optimizer ``optimizer`` (a registry name, e.g. ``"cmaes"``).

    ``protocol``: the per-frame rules (a name of :data:`mocap_gym.problem.PROTOCOLS`, a
    :class:`~mocap_gym.problem.Protocol` or a TOML path; default ``"fair"``). ``hierarchy``:
    None (holistic), ``"paper"`` (the 6 steps of §3.3) or steps as data; the name
    ``"h-<name>"`` is short for ``<name>`` with ``hierarchy="paper"``. ``"psapf"`` takes its
    partitions from the hierarchy (the paper's six steps unless given) when its ``partitions``
    option is not set. The other arguments are those of
    :class:`mocap_gym.problem.SequenceProblem` (a ready one may be passed as ``sequence``; its
    radii and fitness must then be the protocol's). ``blas_threads`` limits BLAS threads while
    tracking (1 by default: the optimizers' matrices are tiny, e.g. CMA-ES's 39×39
    eigendecomposition, where threads cost up to 30× on a busy machine); None leaves BLAS alone.
    ``record``: keep every evaluation's fitness and error (:attr:`TrackResult.traces`, for
    anytime logs). Returns a :class:`TrackResult`.
    """
    from threadpoolctl import threadpool_limits

    limit = (
        contextlib.nullcontext()
        if blas_threads is None
        else threadpool_limits(limits=int(blas_threads), user_api="blas")
    )
    with limit:
        return _track(
            sequence, optimizer, options, protocol=protocol, layout=layout, budget=budget,
            hierarchy=hierarchy, seed=seed, backend=backend, resolution=resolution,
            model_subject=model_subject, frames=frames, divergence_mm=divergence_mm,
            divergence_frames=divergence_frames, progress=progress, record=record,
        )  # fmt: skip


def _track(
    sequence,
    optimizer,
    options,
    *,
    protocol,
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
    record,
) -> TrackResult:
    proto = resolve_protocol(protocol)
    if isinstance(sequence, SequenceProblem):
        sp = sequence
        if not np.allclose(
            sp.layout.radius, get_layout(sp.layout.name, proto.rotation_radius,
                                         proto.translation_radius).radius
        ) or sp.fitness_kind != proto.fitness:  # fmt: skip
            raise ValueError(
                f"the SequenceProblem's radii or fitness are not those of protocol "
                f"{proto.name!r}; build it with mocap_gym.problem.sequence_problem(seq, protocol)"
            )
    else:
        sp = sequence_problem(
            sequence, proto, layout=layout, backend=backend, resolution=resolution,
            model_subject=model_subject,
        )  # fmt: skip
    seq = sp.sequence
    solver = FrameSolver(sp, optimizer, budget, proto, options, hierarchy, record=record)
    idx = frame_indices(len(seq), frames)
    if idx.size == 0:
        raise ValueError("no frames to track")
    if np.any(np.diff(idx) != 1):
        raise ValueError("frames must be consecutive: each frame starts from the previous estimate")
    if np.any(idx < 0) or np.any(idx >= len(seq)):
        raise ValueError(f"frames must lie in 0..{len(seq) - 1} for {seq.name!r}")

    n = idx.size
    out = {k: np.full(n, np.nan) for k in ("error", "fitness", "best", "wall")}
    evals = np.zeros(n, dtype=np.int64)
    kept = np.zeros(n, dtype=bool)
    poses = np.zeros((n, 51))
    traces = []
    estimate = start_pose(seq, int(idx[0]))
    diverged_at, bad_run = None, 0
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n, desc=f"{optimizer} {seq.name}", unit="frame", leave=False)
    for i, t in enumerate(idx):
        start = solver.predict(estimate) if i else estimate
        o = solver.solve(int(t), start, frame_rng(seed, int(t)))
        estimate = o.estimate
        out["wall"][i], out["fitness"][i], out["best"][i] = o.wall_s, o.fitness, o.best_fitness
        out["error"][i] = o.error_mm
        evals[i], kept[i], poses[i] = o.evaluations, o.start_kept, estimate
        if record:
            traces.append(o.trace)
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
        optimizer=solver.spec.label,
        options={k: v for k, v in (options or {}).items() if k != "partitions"},
        layout=sp.layout.name,
        budget=int(budget),
        seed=int(seed),
        hierarchical=solver.spec.hierarchical,
        frames=idx,
        error_mm=out["error"],
        fitness=out["fitness"],
        best_fitness=out["best"],
        evaluations=evals,
        wall_s=out["wall"],
        poses=poses,
        diverged_at=diverged_at,
        protocol=proto.name,
        start_kept=kept,
        traces=traces if record else None,
        meta={
            "backend": sp.renderer.name,
            "resolution": sp.resolution,
            "geometry": sp.geometry,
            "protocol": proto.to_dict(),
            "unapplied_rules": list(solver.unapplied),
        },
    )


def hold_baseline(
    sequence: Sequence | SequenceProblem, layout: str = "39", frames: range | slice | None = None
) -> np.ndarray:
    """Per-frame error (mm, eq. 20) of *not tracking*: holding the start pose on every frame.

    The start pose is the one :func:`track` would start from over ``frames`` (all frames by
    default: the initial pose). The floor any tracker must beat to have tracked anything; on
    short or near-static sequences it is low, and a tracker whose fitness optimum is not at the
    true pose (mask noise, model/subject mismatch) can do worse. Returns one value per frame of
    ``frames``, NaN where the truth is invalid.
    """
    sp = (
        sequence
        if isinstance(sequence, SequenceProblem)
        else SequenceProblem(sequence, layout=layout)
    )
    seq = sp.sequence
    idx = frame_indices(len(seq), frames)
    if idx.size == 0:
        return np.zeros(0)
    held = start_pose(seq, int(idx[0]))
    return np.array([sp.error_mm(held, int(t)) for t in idx])
