"""The fitness's own optimum near the truth: how close to it any search can be expected to end.

A tracker's error has two sources: the *search* (its budget did not find the fitness's optimum)
and the *fitness* (the optimum is not at the true pose: the masks' errors, the tracking model's
shape against the subject's). :func:`optimum_baseline` measures the second without any tracker.
Per frame it runs a long local search started *at* the reachable truth (the layout's DOF true, the
others at the start pose, as every run holds them) and reports the eq.-20 error of the best pose
it evaluated: the pose the fitness prefers near the truth.

The search is pycma's CMA-ES (:data:`OPTIMUM_EVALUATIONS` evaluations, population
:data:`OPTIMUM_POPSIZE`), unbounded, in coordinates scaled per DOF so that its first step is
:data:`OPTIMUM_STEP_RAD` on rotations and :data:`OPTIMUM_STEP_MM` on translations, whatever the
protocol's search radii. Its normal draws come from ``default_rng(SeedSequence(seed,
spawn_key=(t,)))``: the same seed gives the same optima.

How to read it against a track of the same sequence (and the same fitness: kind, tracking-model
geometry, resolution, backend):

* ``optimum_error_mm`` is not a strict lower bound (a search may stop at a worse-fitting pose
  that happens to be closer to the truth), but a tracker whose estimates fit the masks as well
  as the optimum is expected at about this error, and more evaluations will not bring it lower.
* Against :func:`~mocap_gym.tracking.tracker.hold_baseline`: where the optimum's error is
  near holding still's, the sequence moves too little, for these masks and this model, to show
  tracking at all; no optimizer can do much better than not tracking there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mocap_gym._values import integer
from mocap_gym.datasets.sequence import Sequence
from mocap_gym.problem import SequenceProblem, frame_indices, frame_rng, start_pose

__all__ = [
    "OPTIMUM_EVALUATIONS",
    "OPTIMUM_POPSIZE",
    "OPTIMUM_STEP_MM",
    "OPTIMUM_STEP_RAD",
    "FrameOptimum",
    "OptimumBaseline",
    "frame_optimum",
    "optimum_baseline",
]

#: Evaluations of each frame's search.
OPTIMUM_EVALUATIONS = 3000
#: CMA-ES population of the search.
OPTIMUM_POPSIZE = 16
#: First step of the search, rotations (rad) and translations (mm): small, so that the search
#: finds the *nearest* poses the fitness prefers to the truth (the fitness's optimum is a
#: plateau around the truth, and this is its near edge; the steps compared: ``docs/bench.md``).
OPTIMUM_STEP_RAD = 0.0125
OPTIMUM_STEP_MM = 2.5


@dataclass(frozen=True)
class FrameOptimum:
    """One frame's search from the truth: the truth's fitness, the best pose's fitness and error."""

    frame: int
    truth_fitness: float
    fitness: float
    error_mm: float
    pose: np.ndarray  # (51,) full pose of the best evaluation


@dataclass(frozen=True)
class OptimumBaseline:
    """:func:`optimum_baseline` over several frames; arrays are (n,) over ``frames``."""

    frames: np.ndarray
    truth_fitness: np.ndarray
    fitness: np.ndarray
    error_mm: np.ndarray

    @property
    def mean_error_mm(self) -> float:
        """Mean error over the frames with a valid truth (NaN if none)."""
        ok = np.isfinite(self.error_mm)
        return float(self.error_mm[ok].mean()) if ok.any() else float("nan")


def frame_optimum(
    tracking: SequenceProblem,
    t: int,
    base: np.ndarray,
    *,
    evaluations: int = OPTIMUM_EVALUATIONS,
    popsize: int = OPTIMUM_POPSIZE,
    seed: int = 0,
) -> FrameOptimum:
    """The best pose a CMA-ES search started at frame ``t``'s reachable truth finds.

    ``base``: the (51,) pose that holds the DOF outside ``tracking``'s layout (a run's start
    pose). ValueError if the sequence has no true pose for frame ``t``.
    """
    import cma

    evaluations = integer(evaluations, "evaluations", 2)
    popsize = integer(popsize, "popsize", 2)
    seq = tracking.sequence
    t = seq._check_frame(int(t))
    if seq.poses is None or not seq.valid[t] or not np.all(np.isfinite(seq.poses[t])):
        raise ValueError(f"sequence {seq.name!r} has no valid true pose at frame {t}")
    lay = tracking.layout
    base = np.asarray(base, dtype=np.float64)
    truth = lay.to_full(lay.from_full(seq.poses[t]), base=base).reshape(51)
    q0 = lay.from_full(truth)
    scale = np.array([OPTIMUM_STEP_MM if a[0] == "t" else OPTIMUM_STEP_RAD for _, a in lay.dofs])
    fg = tracking.foreground(t)

    def poses(z: np.ndarray) -> np.ndarray:
        return lay.to_full(q0 + z * scale, base=truth).reshape(-1, 51)

    truth_fitness = float(tracking.score(truth[None], fg)[0])
    rng = frame_rng(seed, t)
    es = cma.CMAEvolutionStrategy(
        np.zeros(lay.dim),
        1.0,
        {
            "popsize": popsize,
            "maxfevals": evaluations,
            "seed": float("nan"),  # a seed would make pycma use the global np.random state
            "randn": lambda *shape: rng.standard_normal(shape),
            "verbose": -9,
        },
    )
    best_f, best_z, spent = truth_fitness, np.zeros(lay.dim), 0
    while spent < evaluations and not es.stop():
        z = np.asarray(es.ask(number=min(popsize, evaluations - spent)))
        f = tracking.score(poses(z), fg)
        spent += len(z)
        i = int(np.argmin(f))
        if f[i] < best_f:
            best_f, best_z = float(f[i]), z[i].copy()
        if len(z) < popsize:
            break
        es.tell(list(z), list(f))
    pose = poses(best_z[None])[0]
    return FrameOptimum(t, truth_fitness, best_f, tracking.error_mm(pose, t), pose)


def optimum_baseline(
    sequence: Sequence | SequenceProblem,
    layout: str = "39",
    frames: range | slice | None = None,
    *,
    every: int = 1,
    evaluations: int = OPTIMUM_EVALUATIONS,
    popsize: int = OPTIMUM_POPSIZE,
    seed: int = 0,
) -> OptimumBaseline:
    """Per frame, the error (mm, eq. 20) of the fitness's best pose near the truth.

    ``sequence``: a sequence (scored as :class:`~mocap_gym.problem.SequenceProblem` with
    ``layout`` and its defaults) or a SequenceProblem (its layout, fitness, geometry, backend
    and resolution). ``frames``: those :func:`~mocap_gym.tracking.tracker.track` would track
    (all by default); ``every``: search every k-th of them (from the first), as each frame costs
    ``evaluations`` fitness evaluations. Frames without a valid truth give NaN. The DOF outside
    the layout stay at the start pose of ``frames``, as a track holds them.
    """
    every = integer(every, "every", 1)
    tracking = (
        sequence if isinstance(sequence, SequenceProblem) else SequenceProblem(sequence, layout)
    )
    seq = tracking.sequence
    if seq.poses is None:
        raise ValueError(f"sequence {seq.name!r} has no true poses to search from")
    idx = frame_indices(len(seq), frames)
    base = start_pose(seq, int(idx[0])) if idx.size else None
    idx = idx[::every]
    out = np.full((3, idx.size), np.nan)
    for i, t in enumerate(idx):
        if not seq.valid[t] or not np.all(np.isfinite(seq.poses[t])):
            continue
        o = frame_optimum(
            tracking, int(t), base, evaluations=evaluations, popsize=popsize, seed=seed
        )
        out[:, i] = (o.truth_fitness, o.fitness, o.error_mm)
    return OptimumBaseline(idx.astype(np.int64), out[0], out[1], out[2])
