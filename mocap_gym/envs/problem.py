"""One frame as a black-box problem: normalised search box, budgeted fitness, ground-truth error.

:class:`FrameProblem` is what both the Gymnasium environments and the tracker use. The search
space is the box ``[-1, 1]^D`` of a DOF layout, mapped to poses around a start pose by the
layout's per-DOF radius (SPEC §4): ``pose = start + x · radius``. DOF outside the layout stay
at the start pose's values (rest angles for a reduced layout).

:class:`Tracking` bundles the parts that stay the same over a sequence (renderer, model body,
layout), so a problem per frame is cheap to make.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mocap_gym.body.layouts import DofLayout, get_layout
from mocap_gym.body.mesh import SUBJECTS, BodyModel, load_body
from mocap_gym.datasets.sequence import Sequence
from mocap_gym.fitness.silhouette import Foreground, fitness_from_counts


class BudgetExhausted(RuntimeError):
    """Raised when a problem is asked to evaluate more candidates than its budget allows."""


def resolve_model_body(model_subject: str, sequence: Sequence) -> BodyModel:
    """The tracking model's body: ``"sequence"`` (the recorded subject's shape, when known, as in
    the paper's subject-specific models), ``"model"`` (the neutral body) or a subject name."""
    if model_subject == "sequence":
        return load_body(sequence.subject if sequence.subject in SUBJECTS else "model")
    return load_body(model_subject)


class Tracking:
    """Per-sequence machinery: rig at the working resolution, renderer, model body, layout.

    Arguments: ``sequence``; ``layout`` (``"28"``, ``"39"``, ``"51"``); ``backend`` (a renderer
    name of :func:`mocap_gym.rendering.make_renderer`); ``resolution`` (width, height) to work at,
    or None for the sequence's own; ``model_subject`` (see :func:`resolve_model_body`);
    ``rotation_radius`` (rad) and ``translation_radius`` (mm) of the search box.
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
    ) -> None:
        from mocap_gym.rendering import make_renderer

        if not isinstance(sequence, Sequence):
            raise ValueError(
                f"sequence must be a mocap_gym Sequence, got {type(sequence).__name__}"
            )
        self.sequence = sequence
        self.layout = (
            layout
            if isinstance(layout, DofLayout)
            else get_layout(layout, rotation_radius, translation_radius)
        )
        rig = sequence.rig
        native = (rig.cameras[0].width, rig.cameras[0].height)
        if resolution is not None:
            resolution = (int(resolution[0]), int(resolution[1]))
            if min(resolution) <= 0:
                raise ValueError(f"resolution must be positive (width, height), got {resolution}")
            if resolution != native:
                rig = rig.scaled(*resolution)
        self.resolution = resolution or native
        self.native = native
        self.rig = rig
        self.body = resolve_model_body(model_subject, sequence)
        self.renderer = make_renderer(backend, rig, self.body)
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

    def problem(self, t: int, start_pose: np.ndarray, budget: int) -> FrameProblem:
        return FrameProblem(self, int(t), np.asarray(start_pose, dtype=np.float64), int(budget))

    def error_mm(self, full_pose: np.ndarray, t: int) -> float:
        """Eq. 20: mean distance (mm) between the model's and the true markers of frame t.

        NaN for a frame without valid ground truth.
        """
        truth = self.sequence.markers[t]
        if not self.sequence.valid[t] or not np.all(np.isfinite(truth)):
            return float("nan")
        est = self.body.markers(np.asarray(full_pose)[None])[0]
        return float(np.linalg.norm(est - truth, axis=1).mean())


@dataclass
class FrameProblem:
    """Frame ``t`` with a start pose and a budget. ``evaluate`` spends evaluations."""

    tracking: Tracking
    frame: int
    start_pose: np.ndarray  # (51,)
    budget: int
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
        self.tracking.sequence._check_frame(self.frame)
        self.fg = self.tracking.foreground(self.frame)
        # reference value, not counted in the budget
        self.start_fitness = float(self.fitness_of(self.start_pose[None])[0])

    @property
    def dim(self) -> int:
        return self.tracking.layout.dim

    @property
    def remaining(self) -> int:
        return self.budget - self.evaluations

    def to_full(self, x: np.ndarray) -> np.ndarray:
        """Normalised candidates (N, D) in [-1, 1] → full poses (N, 51)."""
        lay = self.tracking.layout
        x = np.asarray(x, dtype=np.float64)
        return lay.to_full(lay.from_full(self.start_pose) + x * lay.radius, base=self.start_pose)

    def check_candidates(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise ValueError(
                f"candidates must be an (n, {self.dim}) array in [-1, 1] (layout "
                f"{self.tracking.layout.name}), got shape {x.shape}"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError("candidates contain NaN or infinite values")
        if np.any(np.abs(x) > 1.0 + 1e-12):
            raise ValueError(
                f"candidates must lie in the normalised box [-1, 1]; max |x| = {np.abs(x).max():.4g}"
            )
        return np.clip(x, -1.0, 1.0)

    def fitness_of(self, full: np.ndarray) -> np.ndarray:
        """Fitness (N,) of full poses (N, 51), outside the budget (diagnostics, references)."""
        c = self.tracking.renderer.counts(full, self.fg)
        return fitness_from_counts(c[..., 0], c[..., 1], self.fg.area).mean(axis=1)

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        """Fitness (n,) of normalised candidates (n, D); spends n evaluations."""
        x = self.check_candidates(x)
        if len(x) > self.remaining:
            raise BudgetExhausted(
                f"asked for {len(x)} evaluations with {self.remaining} left of {self.budget}"
            )
        f = self.fitness_of(self.to_full(x)) if len(x) else np.zeros(0)
        self.evaluations += len(x)
        if len(f):
            i = int(np.argmin(f))
            if f[i] < self.best_fitness:
                self.best_fitness = float(f[i])
                self.best_x = x[i].copy()
        return f

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.evaluate(x)

    def best_pose(self) -> np.ndarray:
        """(51,) full pose of the best candidate so far (the start pose before any evaluation)."""
        if self.best_x is None:
            return self.start_pose.copy()
        return self.to_full(self.best_x[None])[0]

    def error_mm(self, full_pose: np.ndarray) -> float:
        return self.tracking.error_mm(full_pose, self.frame)
