"""Solving frames under a protocol: build each frame's optimizer, run it, pick the estimate.

:class:`FrameSolver` is the one place where a :class:`~mocap_gym.problem.protocol.Protocol`
turns into optimizer options and per-frame rules. The tracker runs :meth:`FrameSolver.solve`
frame after frame; ``mocap_gym/Control-v0`` calls :meth:`FrameSolver.begin`, drives the
optimizer itself, and ends the frame with :meth:`FrameSolver.end`.

Per frame, in order:

1. *Start pose*: the previous estimate, or a prediction from the last two (``prediction``).
2. *Reserved evaluations* (``elitism_cost = "budget"``): one for the start pose when the
   protocol has start-pose elitism, one more for an estimate that is not itself evaluated
   (``estimate`` "mean" or "recommend" under ``elitism = "all"``). The optimizer gets the rest.
3. *The optimizer*: the family's :class:`~mocap_gym.problem.protocol.SearchRules` (first
   population, spread, boundary, hierarchical keep rule), the split, and, with ``carry``, the
   state the previous frame's optimizer handed over (re-centred on the new start pose).
4. *Ask/tell* until the optimizer's budget is spent or it stops.
5. *The estimate* (``estimate``), then elitism ``"all"``: a start pose that fits better wins.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from mocap_gym.problem.algorithm import AlgorithmSpec, Hierarchy, parse_algorithm
from mocap_gym.problem.frame import FrameProblem, SequenceProblem
from mocap_gym.problem.protocol import Protocol, resolve_protocol

__all__ = [
    "FrameOutcome",
    "FrameSolver",
    "elitist_estimate",
    "sequence_problem",
    "validate_algorithm",
]


def sequence_problem(
    sequence,
    protocol: str | Protocol | None = None,
    *,
    layout: str = "39",
    backend: str = "fast",
    resolution: tuple[int, int] | None = None,
    model_subject: str = "sequence",
) -> SequenceProblem:
    """A :class:`SequenceProblem` set up as ``protocol`` says (radii, fitness, geometry)."""
    p = resolve_protocol(protocol)
    return SequenceProblem(
        sequence,
        layout=layout,
        backend=backend,
        resolution=resolution,
        model_subject=model_subject,
        rotation_radius=p.rotation_radius,
        translation_radius=p.translation_radius,
        fitness=p.fitness,
        geometry=p.geometry,
    )


@dataclass
class FrameOutcome:
    """What one solved frame gives: the estimate and its bookkeeping."""

    frame: int
    estimate: np.ndarray  # (51,) full pose
    fitness: float  # the estimate's fitness (outside the budget: a diagnostic)
    best_fitness: float  # best fitness evaluated in the frame
    evaluations: int
    error_mm: float
    wall_s: float
    start_kept: bool  # elitism replaced the optimizer's estimate by the start pose
    trace: tuple[np.ndarray, np.ndarray] | None = None  # (fitness, error_mm) per evaluation


class FrameSolver:
    """Run one algorithm frame after frame on a :class:`SequenceProblem` under a protocol.

    Args:
        sequence_problem: the sequence, its renderer and layout (radii must be the protocol's:
            build it with :func:`sequence_problem`).
        algorithm: a zoo name, ``"h-<name>"`` for its hierarchical form.
        budget: fitness evaluations per frame (reserved ones included).
        protocol: a :class:`Protocol`, a name, or None for the default.
        options: optimizer options; they override the protocol's.
        hierarchy: None, ``"paper"`` or steps as data (see :func:`parse_algorithm`).
        record: keep every evaluation's fitness and error (anytime logs).
    """

    def __init__(
        self,
        sequence_problem: SequenceProblem,
        algorithm: str,
        budget: int,
        protocol: str | Protocol | None = None,
        options: dict[str, Any] | None = None,
        hierarchy: Hierarchy | str | None = None,
        record: bool = False,
    ) -> None:
        self.sp = sequence_problem
        self.protocol = resolve_protocol(protocol)
        self.spec: AlgorithmSpec = parse_algorithm(algorithm, hierarchy)
        if isinstance(budget, bool) or not isinstance(budget, int | np.integer):
            raise ValueError(f"budget must be an int >= 1 (evaluations per frame), got {budget!r}")
        self.budget = int(budget)
        if self.budget < 1:
            raise ValueError(f"budget must be an int >= 1 (evaluations per frame), got {budget!r}")
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict of optimizer options, got {options!r}")
        self.user_options = dict(options or {})
        self.record = bool(record)
        self.rules = self.protocol.rules_for(self.spec.base)
        self.reserved_start = self.protocol.elitism != "none" and (
            self.protocol.elitism_cost == "budget"
        )
        self.reserved_estimate = (
            self.protocol.elitism == "all"
            and self.protocol.elitism_cost == "budget"
            and self.rules.estimate != "best"
        )
        self.optimizer_budget = self.budget - int(self.reserved_start) - int(self.reserved_estimate)
        if self.optimizer_budget < 1:
            raise ValueError(
                f"budget {self.budget} leaves no evaluation to the optimizer after the "
                f"{self.budget - self.optimizer_budget} the protocol {self.protocol.name!r} reserves"
            )
        self._warm = None  # (state, start pose it was taken at)
        self._history: list[np.ndarray] = []  # recent estimates, for prediction
        self._last_frame: int | None = None
        self.options = self._optimizer_options()
        if self.options.get("diffusion") == "capped_moments" and self.spec.hierarchical:
            raise ValueError(
                f"{self.spec.label!r}: diffusion='capped_moments' takes its moments over the whole "
                "pose and does not apply to a hierarchical run's steps; run 'apf' or 'psapf'"
            )
        # validate the optimizer and its options now, not in the first frame
        self._make(np.random.default_rng(0), None, None)

    # --------------------------------------------------------------------------- building
    @property
    def bounded(self) -> bool:
        return self.rules.boundary != "none"

    def _spread(self) -> float | np.ndarray | None:
        s = self.rules.spread
        if s is None or isinstance(s, float):
            return s
        lay = self.sp.layout
        absolute = np.array(
            [s["translation"] if axis[0] == "t" else s["rotation"] for _, axis in lay.dofs]
        )
        return absolute / lay.radius

    def _optimizer_options(self) -> dict[str, Any]:
        """The protocol's rules as options of the zoo optimizer (the user's win)."""
        import optimizers

        rules, base = self.rules, self.spec.base
        accepted = optimizers.options_of(base)

        def takes(key: str) -> bool:
            return accepted is None or key in accepted

        opts: dict[str, Any] = {}
        #: protocol rules this optimizer takes no option for (a user's optimizer, nevergrad's):
        #: they do not apply to it, and results say so (``TrackResult.meta["unapplied_rules"]``)
        self.unapplied: list[str] = []
        spread = self._spread()
        if rules.init != "default":
            if base == "cmaes":
                if rules.init != "gaussian":
                    raise ValueError(
                        f"protocol {self.protocol.name!r}: CMA-ES samples a Gaussian; "
                        f"init={rules.init!r} does not apply to it"
                    )
                opts["sigma0"] = spread
            elif takes("init") and takes("spread0"):
                opts["init"], opts["spread0"] = rules.init, spread
            else:
                self.unapplied.append(f"init={rules.init}")
        if rules.boundary != "clip":
            if takes("boundary"):
                opts["boundary"] = rules.boundary
            else:
                self.unapplied.append(f"boundary={rules.boundary}")
        opts.update(rules.options)
        if base == "psapf" and rules.partitions not in (None, "hierarchy"):
            from mocap_gym.body.layouts import PSAPF_PARTITION_SETS, partition_blocks

            sets = PSAPF_PARTITION_SETS[rules.partitions]
            opts["partitions"] = [b.tolist() for b in partition_blocks(self.sp.layout, sets)]
        opts.update(self.user_options)
        return self.spec.options(self.sp.layout, opts)

    def _frame_options(self, problem: FrameProblem) -> dict[str, Any]:
        """Options that depend on the frame's start pose: APF's ``diffusion="capped_moments"``
        takes moments of the coordinates about the zero pose (rest angles, the world origin) in
        rad and m, as the authors' code does on its absolute particles, so it gets the zero pose
        in box coordinates and the box unit in rad / m (unless the user's options give them)."""
        if self.options.get("diffusion") != "capped_moments":
            return {}
        lay = self.sp.layout
        out: dict[str, Any] = {}
        if "moment_origin" not in self.user_options:
            out["moment_origin"] = problem.to_normalised(np.zeros(51))[0]
        if "moment_unit" not in self.user_options:
            translation = np.array([axis[0] == "t" for _, axis in lay.dofs])
            out["moment_unit"] = np.where(translation, lay.radius / 1000.0, lay.radius)
        return out

    def _hierarchy_kwargs(self, start_fitness: float | None) -> dict[str, Any]:
        if not self.spec.hierarchical:
            return {}
        p, out = self.protocol, {}
        if p.elitism != "none" and start_fitness is not None:
            out["f0"] = start_fitness
        if self.rules.step_keep != "if_not_worse":
            out["keep"] = self.rules.step_keep
        if self.rules.step_estimate is not None:
            out["step_estimate"] = self.rules.step_estimate
        elif self.rules.estimate == "mean":
            out["step_estimate"] = "mean"
        if p.split != "even":
            out["split"] = p.split
        return out

    def _make(
        self,
        rng: np.random.Generator,
        start_fitness: float | None,
        warm,
        frame_options: dict[str, Any] | None = None,
    ):
        import optimizers

        dim = self.sp.layout.dim
        extra = {"warm_start": warm} if warm is not None else {}
        extra.update(frame_options or {})
        return optimizers.make(
            self.spec.base,
            lower=-np.ones(dim),
            upper=np.ones(dim),
            budget=self.optimizer_budget,
            rng=rng,
            x0=np.zeros(dim),
            hierarchy=self.spec.blocks(self.sp.layout),
            **self._hierarchy_kwargs(start_fitness),
            **extra,
            **self.options,
        )

    def probe(self):
        """A throwaway optimizer as the frames get it (to read its knobs, say)."""
        return self._make(np.random.default_rng(0), None, None)

    def _carries(self) -> bool:
        c = self.protocol.carry
        return c == "all" or (c == "apf" and self.spec.family == "apf")

    # --------------------------------------------------------------------------- frames
    def predict(self, estimate: np.ndarray) -> np.ndarray:
        """The start pose of the next frame from the last estimate (and the one before)."""
        p = self.protocol
        if p.prediction == "none" or len(self._history) < 2:
            # (the history holds the estimates of the last frames solved in a row)
            return np.asarray(estimate, dtype=np.float64).copy()
        hist = np.asarray(self._history)  # (k, 51), oldest first
        t = np.arange(len(hist), dtype=np.float64)
        t -= t.mean()
        slope = (t[:, None] * (hist - hist.mean(axis=0))).sum(axis=0) / (t * t).sum()
        step = p.prediction_damping * slope
        if p.prediction == "root":
            mask = np.zeros(51, dtype=bool)
            mask[:3] = True
            step = np.where(mask, step, 0.0)
        return np.asarray(estimate, dtype=np.float64) + step

    def begin(self, t: int, start: np.ndarray, rng: np.random.Generator):
        """Frame ``t``'s problem and optimizer, starting at ``start`` (51,).

        State carried over (``carry``) and the prediction's history only serve the frame right
        after the last one ended; any other frame starts afresh.
        """
        if self._last_frame is None or int(t) != self._last_frame + 1:
            self._warm, self._history = None, []
        problem = self.sp.problem(
            int(t), start, self.budget, bounded=self.bounded, record=self.record
        )
        f0 = problem.start_fitness
        if self.reserved_start:
            f0 = float(problem.evaluate(np.zeros((1, problem.dim)))[0])
        warm = None
        if self._warm is not None and self._carries():
            state, old_start = self._warm
            offset = (
                problem.to_normalised(start[None])[0] - problem.to_normalised(old_start[None])[0]
            )
            warm = state.recentred(offset) if np.any(offset) else state
        opt = self._make(rng, f0, warm, self._frame_options(problem))
        return problem, opt

    def finished(self, problem: FrameProblem, opt) -> bool:
        """The frame's search is over: the optimizer's budget is spent, or it stops."""
        limit = problem.budget - int(self.reserved_estimate)
        return problem.evaluations >= limit or bool(opt.stop())

    def run(self, problem: FrameProblem, opt) -> None:
        """Ask/tell until :meth:`finished`."""
        while not self.finished(problem, opt):
            x = opt.ask()
            opt.tell(x, problem.evaluate(x))

    def end(self, problem: FrameProblem, opt) -> tuple[np.ndarray, bool]:
        """The frame's estimate (51,) under the protocol, and whether elitism kept the start."""
        kind = self.rules.estimate
        if kind == "best" and problem.best_x is not None:
            x = problem.best_x
        elif kind == "mean" and not self.spec.hierarchical:
            x = np.asarray(opt.mean(), dtype=np.float64)
        else:  # "recommend"; a hierarchical run's "mean" is its steps' (step_estimate)
            x = np.asarray(opt.recommend(), dtype=np.float64)
        if self.bounded:
            x = np.clip(x, -1.0, 1.0)
        estimate = problem.to_full(x[None])[0]
        kept = False
        if self.protocol.elitism == "all":
            if kind == "best" and problem.best_x is not None:
                f_est = problem.best_fitness
            elif self.reserved_estimate and problem.remaining > 0:
                f_est = float(problem.evaluate(x[None])[0])
            else:
                f_est = float(problem.fitness_of(estimate[None])[0])
            estimate, kept = elitist_estimate(self.protocol, problem, estimate, f_est)
        if self._carries():
            state = opt.warm_state() if hasattr(opt, "warm_state") else None
            self._warm = None if state is None else (state, problem.start_pose.copy())
        keep = self.protocol.prediction_window - 1
        self._history = [*self._history[-keep:], estimate.copy()]
        self._last_frame = problem.frame
        return estimate, kept

    def solve(self, t: int, start: np.ndarray, rng: np.random.Generator) -> FrameOutcome:
        """Solve frame ``t`` from ``start`` (see the module docstring)."""
        t0 = time.perf_counter()
        problem, opt = self.begin(t, start, rng)
        self.run(problem, opt)
        estimate, kept = self.end(problem, opt)
        wall = time.perf_counter() - t0
        return FrameOutcome(
            frame=int(t),
            estimate=estimate,
            fitness=float(problem.fitness_of(estimate[None])[0]),
            best_fitness=float(problem.best_fitness),
            evaluations=int(problem.evaluations),
            error_mm=problem.error_mm(estimate),
            wall_s=wall,
            start_kept=kept,
            trace=problem.trace if self.record else None,
        )


def elitist_estimate(
    protocol: Protocol, problem: FrameProblem, estimate: np.ndarray, fitness: float
) -> tuple[np.ndarray, bool]:
    """The frame's estimate under the protocol's start-pose elitism, and whether the start pose
    was kept: under ``elitism = "all"`` the start pose replaces an ``estimate`` (51,) whose
    ``fitness`` is not at least as good as the start's (``docs/protocols.md``); under
    ``"hierarchical"`` and ``"none"`` the estimate stands (a hierarchical step's own elitism
    acts inside the optimizer). :meth:`FrameSolver.end` and the environments use this rule."""
    if protocol.elitism == "all" and not fitness <= problem.start_fitness:
        return problem.start_pose.copy(), True
    return estimate, False


class _LayoutOnly:
    """Stands in for a :class:`SequenceProblem` where only the layout is needed."""

    def __init__(self, layout) -> None:
        self.layout = layout


def validate_algorithm(
    algorithm: str,
    layout: str,
    budget: int,
    protocol: str | Protocol | None = None,
    options: dict[str, Any] | None = None,
) -> None:
    """Check that ``algorithm`` builds on ``layout`` at ``budget`` under ``protocol`` without a
    sequence or renderer (grids validate every run this way before running any); a
    ValueError says what is wrong."""
    from mocap_gym.body.layouts import get_layout
    from optimizers.hierarchical import apportion

    p = resolve_protocol(protocol)
    lay = get_layout(layout, p.rotation_radius, p.translation_radius)
    solver = FrameSolver(_LayoutOnly(lay), algorithm, budget, p, options)  # type: ignore[arg-type]
    blocks = solver.spec.blocks(lay)
    if blocks is not None:
        import optimizers

        shares = apportion(solver.optimizer_budget, [1.0] * len(blocks))
        if min(shares) < 1:
            raise ValueError(
                f"the hierarchy's {len(blocks)} steps get less than one evaluation each; raise "
                "the budget"
            )
        # each step's optimizer with the budget an even split gives it
        for block, share in zip(blocks, shares, strict=True):
            n = len(block)
            optimizers.make(
                solver.spec.base, dim=n, budget=share, rng=0, x0=np.zeros(n), **solver.options
            )
