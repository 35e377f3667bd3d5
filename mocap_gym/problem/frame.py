"""One frame as a black-box problem: normalised search box, budgeted fitness, ground-truth error.

:class:`FrameProblem` is what the Gymnasium environments, the tracker and the bench evaluate.
The search space is the box ``[-1, 1]^D`` of a DOF layout, mapped to poses around a start pose by
the layout's per-DOF search radius (paper §3.3): ``pose = start + x · radius``. DOF outside the
layout stay at the start pose's values (rest angles for a reduced layout). Under a protocol with
unbounded search (``boundary = "none"``) candidates may leave the box; the box then only sets
the scale.

:class:`SequenceProblem` bundles what stays the same over a sequence (rig at the working
resolution, renderer, model body, layout, fitness), so a problem per frame is cheap to make.
One evaluation: :meth:`FrameProblem.evaluate` → the renderer's ``fitness`` (its ``counts``,
then eq. 4–5 as in :func:`mocap_gym.fitness.candidate_fitness`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mocap_gym.body.layouts import DofLayout, get_layout
from mocap_gym.body.mesh import SUBJECTS, BodyModel, load_body
from mocap_gym.datasets.sequence import Sequence
from mocap_gym.fitness import FITNESS
from mocap_gym.rendering.foreground import Foreground
from optimizers.optimizer import BudgetExhaustedError

__all__ = ["FrameProblem", "SequenceProblem", "resolve_model_body"]


def resolve_model_body(model_subject: str, sequence: Sequence) -> BodyModel:
    """The tracking model's body: ``"sequence"`` (the recorded subject's shape, when known, as in
    the paper's subject-specific models), ``"model"`` (the neutral body) or a subject name."""
    if model_subject == "sequence":
        return load_body(sequence.subject if sequence.subject in SUBJECTS else "model")
    return load_body(model_subject)


def _resolution(value, native: tuple[int, int]) -> tuple[int, int]:
    if value is None:
        return native
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != 2:
        raise ValueError(f"resolution must be (width, height) in pixels, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | np.integer | float) or v != int(v):
            raise ValueError(f"resolution must be two positive ints (width, height), got {value!r}")
        out.append(int(v))
    if min(out) <= 0:
        raise ValueError(f"resolution must be positive (width, height), got {value!r}")
    return out[0], out[1]


class SequenceProblem:
    """Per-sequence machinery: rig at the working resolution, renderer, model body, layout.

    Arguments: ``sequence``; ``layout`` (``"28"``, ``"39"``, ``"51"`` or a DofLayout);
    ``backend`` (a renderer name of :func:`mocap_gym.rendering.make_renderer`); ``resolution``
    (width, height) to work at, or None for the sequence's own; ``model_subject`` (see
    :func:`resolve_model_body`); ``rotation_radius`` (rad) and ``translation_radius`` (mm) of
    the search box; ``fitness`` (``"silhouette"``: eq. 4–5, or ``"xor"``); ``geometry`` of the
    tracking model (the renderer's ``GEOMETRIES``).
    """

    def __init__(
        self,
        sequence: Sequence,
        layout: str | DofLayout = "39",
        backend: str = "fast",
        resolution: tuple[int, int] | None = None,
        model_subject: str = "sequence",
        rotation_radius: float = 0.5,
        translation_radius: float = 100.0,
        fitness: str = "silhouette",
        geometry: str = "parts",
    ) -> None:
        from mocap_gym.rendering import make_renderer

        if not isinstance(sequence, Sequence):
            raise ValueError(
                f"sequence must be a mocap_gym Sequence, got {type(sequence).__name__}"
            )
        if fitness not in FITNESS:
            raise ValueError(f"fitness must be one of {list(FITNESS)}, got {fitness!r}")
        self.sequence = sequence
        self.layout = (
            layout
            if isinstance(layout, DofLayout)
            else get_layout(layout, rotation_radius, translation_radius)
        )
        rig = sequence.rig
        native = (rig.cameras[0].width, rig.cameras[0].height)
        resolution = _resolution(resolution, native)
        if resolution != native:
            rig = rig.scaled(*resolution)
        self.resolution = resolution
        self.native = native
        self.rig = rig
        self.fitness_kind = fitness
        self.body = resolve_model_body(model_subject, sequence)
        extra = {} if geometry == "parts" else {"geometry": geometry}
        self.renderer = make_renderer(backend, rig, self.body, **extra)
        self.geometry = geometry
        self._fg: dict[int, Foreground] = {}

    def foreground(self, t: int) -> Foreground:
        """Frame t's foreground at the working resolution (cached for the current frame)."""
        if t not in self._fg:
            self._fg.clear()
            if self.resolution == self.native:
                fg = self.sequence.foreground(t)
            else:
                import cv2

                # area averaging when shrinking (a pixel is foreground if half of it is),
                # nearest neighbour when enlarging
                interp = (
                    cv2.INTER_AREA if self.resolution[0] < self.native[0] else cv2.INTER_NEAREST
                )
                masks = self.sequence.masks(t).astype(np.uint8) * 255
                fg = Foreground(
                    np.stack([cv2.resize(m, self.resolution, interpolation=interp) for m in masks])
                    >= 128
                )
            self._fg[t] = fg
        return self._fg[t]

    def problem(
        self,
        t: int,
        start_pose: np.ndarray,
        budget: int,
        *,
        bounded: bool = True,
        record: bool = False,
    ) -> FrameProblem:
        return FrameProblem(
            self,
            int(t),
            np.asarray(start_pose, dtype=np.float64),
            int(budget),
            bounded=bounded,
            record=record,
        )

    def score(self, full: np.ndarray, fg: Foreground) -> np.ndarray:
        """Fitness (N,) of full poses (N, 51) against ``fg``, outside any budget.

        The renderer's :meth:`~mocap_gym.rendering.base.SilhouetteRenderer.fitness`: the values
        of :func:`mocap_gym.fitness.candidate_fitness` of its counts (the fast backend computes
        eq. 4–5 in the same compiled call as the counts).
        """
        return self.renderer.fitness(full, fg, self.fitness_kind)

    def errors_mm(self, full_poses: np.ndarray, t: int) -> np.ndarray:
        """Eq. 20 for a batch: (N,) mean marker distance (mm) of full poses (N, 51) in frame t.

        NaN for a frame without valid ground truth.
        """
        full_poses = np.asarray(full_poses, dtype=np.float64).reshape(-1, 51)
        truth = self.sequence.markers[t]
        if not self.sequence.valid[t] or not np.all(np.isfinite(truth)):
            return np.full(len(full_poses), np.nan)
        est = self.body.markers(full_poses)
        return np.linalg.norm(est - truth[None], axis=2).mean(axis=1)

    def error_mm(self, full_pose: np.ndarray, t: int) -> float:
        """Eq. 20: mean distance (mm) between the model's and the true markers of frame t."""
        return float(self.errors_mm(np.asarray(full_pose)[None], t)[0])


@dataclass
class FrameProblem:
    """Frame ``frame`` with a start pose and a budget. ``evaluate`` spends evaluations.

    ``bounded``: candidates must lie in ``[-1, 1]^D`` (else any finite value is taken: an
    unbounded protocol). ``record``: keep every evaluation's fitness and eq.-20 error in order
    (:attr:`trace`), for anytime logs.
    """

    sequence_problem: SequenceProblem
    frame: int
    start_pose: np.ndarray  # (51,)
    budget: int
    bounded: bool = True
    record: bool = False
    evaluations: int = 0
    best_fitness: float = float("inf")
    best_x: np.ndarray | None = None
    start_fitness: float = field(default=float("nan"))

    def __post_init__(self) -> None:
        if self.budget < 1:
            raise ValueError(f"budget must be >= 1 evaluation, got {self.budget}")
        if self.start_pose.shape != (51,) or not np.all(np.isfinite(self.start_pose)):
            raise ValueError(
                f"start_pose must be a finite (51,) full pose, got {self.start_pose.shape}"
            )
        self.sequence_problem.sequence._check_frame(self.frame)
        lay = self.sequence_problem.layout
        # what to_full adds each candidate to: the layout's DOF of the start pose, and its radii
        self._start_dofs = lay.from_full(self.start_pose)
        self._index, self._radius = lay.index, lay.radius
        self.fg = self.sequence_problem.foreground(self.frame)
        # reference value, not counted in the budget
        self.start_fitness = float(self.fitness_of(self.start_pose[None])[0])
        self._trace_f: list[np.ndarray] = []
        self._trace_e: list[np.ndarray] = []

    @property
    def dim(self) -> int:
        return self.sequence_problem.layout.dim

    @property
    def remaining(self) -> int:
        return self.budget - self.evaluations

    def to_full(self, x: np.ndarray) -> np.ndarray:
        """Normalised candidates (N, D) (1 = the search radius) → full poses (N, 51)."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise ValueError(f"candidates must have shape (N, {self.dim}), got {x.shape}")
        full = np.empty((len(x), 51))
        full[:] = self.start_pose
        full[:, self._index] = self._start_dofs + x * self._radius
        return full

    def to_normalised(self, full: np.ndarray) -> np.ndarray:
        """Full poses (N, 51) → normalised coordinates (N, D) around this frame's start pose."""
        lay = self.sequence_problem.layout
        full = np.asarray(full, dtype=np.float64).reshape(-1, 51)
        return (lay.from_full(full) - lay.from_full(self.start_pose)) / lay.radius

    def check_candidates(self, x) -> np.ndarray:
        """``x`` as an (n, D) float64 array; a ValueError says what was wrong."""
        arr = np.asarray(x)
        if arr.dtype.kind not in "iuf":
            raise ValueError(
                f"candidates must be a real (n, {self.dim}) array (layout "
                f"{self.sequence_problem.layout.name}), got dtype {arr.dtype}"
            )
        arr = np.asarray(arr, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != self.dim:
            raise ValueError(
                f"candidates must be an (n, {self.dim}) array in [-1, 1] (layout "
                f"{self.sequence_problem.layout.name}), got shape {arr.shape}"
            )
        if not arr.size:
            return arr
        # one pass: the largest |x| is NaN or inf exactly when some value is
        top = float(np.abs(arr).max())
        if not np.isfinite(top):
            raise ValueError("candidates contain NaN or infinite values")
        if self.bounded and top > 1.0:
            if top > 1.0 + 1e-12:
                raise ValueError(
                    f"candidates must lie in the normalised box [-1, 1]; max |x| = {top:.4g}"
                )
            arr = np.clip(arr, -1.0, 1.0)
        return arr

    def fitness_of(self, full: np.ndarray) -> np.ndarray:
        """Fitness (N,) of full poses (N, 51), outside the budget (diagnostics, references)."""
        return self.sequence_problem.score(full, self.fg)

    def evaluate(self, x) -> np.ndarray:
        """Fitness (n,) of normalised candidates (n, D); spends n evaluations."""
        return self.evaluate_checked(self.check_candidates(x))

    def evaluate_checked(self, x: np.ndarray) -> np.ndarray:
        """:meth:`evaluate` for candidates that :meth:`check_candidates` returned."""
        if len(x) > self.remaining:
            raise BudgetExhaustedError(
                f"asked for {len(x)} evaluations with {self.remaining} left of {self.budget}"
            )
        if not len(x):
            return np.zeros(0)
        full = self.to_full(x)
        f = self.fitness_of(full)
        self.evaluations += len(x)
        i = int(np.argmin(f))
        if f[i] < self.best_fitness:
            self.best_fitness = float(f[i])
            self.best_x = x[i].copy()
        if self.record:
            self._trace_f.append(f.copy())
            self._trace_e.append(self.sequence_problem.errors_mm(full, self.frame))
        return f

    def __call__(self, x) -> np.ndarray:
        return self.evaluate(x)

    @property
    def trace(self) -> tuple[np.ndarray, np.ndarray]:
        """``(fitness, error_mm)``, each (evaluations,), in evaluation order (``record=True``)."""
        if not self._trace_f:
            return np.zeros(0), np.zeros(0)
        return np.concatenate(self._trace_f), np.concatenate(self._trace_e)

    def best_pose(self) -> np.ndarray:
        """(51,) full pose of the best candidate so far (the start pose before any evaluation)."""
        if self.best_x is None:
            return self.start_pose.copy()
        return self.to_full(self.best_x[None])[0]

    def error_mm(self, full_pose: np.ndarray) -> float:
        return self.sequence_problem.error_mm(full_pose, self.frame)
