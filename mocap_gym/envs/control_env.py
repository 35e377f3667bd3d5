"""``mocap_gym/Control-v0``: dynamic algorithm configuration of a zoo optimizer on mocap frames."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mocap_gym.datasets.sequence import Sequence
from mocap_gym.envs.episodes import SequenceEpisodes, check_int, problem_args
from mocap_gym.problem import FrameSolver, Protocol

FEATURES = (
    "budget_left",  # fraction of the frame's budget left
    "best_fitness",  # best fitness so far in the frame
    "gen_min",  # min fitness of the last generation
    "gen_mean",  # mean fitness of the last generation
    "gen_std",  # std of the last generation's fitness
    "improvement",  # best fitness improvement in the last generation (>= 0)
    "stagnation",  # generations since the best improved, / 10, clipped to 1
    "spread",  # the optimizer's state: sigma (CMA-ES) or the population's mean std, in box units
    "step_progress",  # hierarchical: fraction of the hierarchy steps finished; else 0
    "start_fitness",  # fitness of the start pose
)


class ControlEnv(SequenceEpisodes, gym.Env):
    """
    ## Description
    Dynamic algorithm configuration on markerless motion capture. The optimizer of the zoo runs
    inside the environment on one frame (or, with ``episode="sequence"``, on every frame of a
    sequence in turn, each starting from the previous estimate); **one step is one generation**:
    before it the agent sets the optimizer's control knobs, then the env asks a generation,
    evaluates its silhouette fitness (paper eq. 4–5) and tells it. The fitness the optimizer sees
    differs from the score (mm of marker error, reported in ``info`` at each frame's end only).

    ## Action Space
    ``Box(-1, 1, (k,), float64)``, one entry per knob that the optimizer class declares
    (``optimizers.<Class>.knobs``, each a :class:`optimizers.Knob` with a range and a scale),
    mapped onto the knob's range on its scale (−1 → low, +1 → high, geometrically for a
    ``"log"`` knob; values outside [−1, 1] are clipped, and ``info["clipped"]`` says so;
    ``info["knobs"]`` gives the values applied, in natural units). The zoo's knobs:

    | optimizer | knobs (natural range, scale) |
    |---|---|
    | cmaes | sigma ∈ [1e-4, 2] search radii, log (σ carried over between frames under ``carry``) |
    | apf, psapf | survival_rate ∈ [0.05, 0.95] (paper: 0.5) |
    | pso | inertia ∈ [0.1, 2.0] (the schedule's ω) |
    | de, de-rand-1-bin | F ∈ [0.05, 1.5], CR ∈ [0, 1] |

    With ``hierarchical=True`` a last knob ``share`` ∈ [0, 1] sets, whenever a hierarchy step
    is about to start, the share of the remaining budget it gets (the rest is split evenly over
    the steps after it); before the other steps it is ignored.

    ## Observation Space
    ``Box(0, 1, (10,), float64)`` of the features in :data:`FEATURES`, in this order:
    budget_left, best_fitness, gen_min, gen_mean, gen_std, improvement, stagnation, spread
    (σ or population std in box units, clipped to 1), step_progress, start_fitness. Never NaN.

    ## Rewards
    ``reward="final"`` (default): 0 on every step and ``−best_fitness`` of the frame on the
    step that spends its budget. ``reward="shaped"``: the best-fitness improvement at every
    step (an episode's return is then ``f(start) − f(best)`` per frame). ``info`` names the term.

    ## Starting State
    ``reset(seed, options)``: ``sequence`` (name or index), ``frame`` (default: the next frame,
    0 at first), ``start_pose`` (default as in Frame-v0: the previous estimate when frames follow,
    else the initial pose / the previous ground-truth pose). The optimizer is seeded from
    ``np_random``.

    ## Episode End
    ``episode="frame"``: truncated when the frame's budget is spent. ``episode="sequence"``:
    truncated when the last frame's budget is spent. Never terminated. Stepping afterwards
    raises.

    ## Arguments
    | parameter | type | default | meaning |
    |---|---|---|---|
    | sequences | str, Sequence or list | "builtin-small/S1_walking" | instances |
    | optimizer | str | "cmaes" | a zoo name with knobs (see the table) |
    | options | dict | {} | the optimizer's options |
    | hierarchical | bool | False | run it as H-X on the paper's 6 steps |
    | layout | str | "39" | DOF layout |
    | budget | int | 500 | evaluations per frame |
    | backend | str | "fast" | silhouette renderer |
    | resolution | (int, int) or None | None | working (width, height) |
    | episode | str | "frame" | "frame" or "sequence" |
    | reward | str | "final" | "final" or "shaped" |
    | model_subject | str | "sequence" | tracking body (see Frame-v0) |
    | blas_threads | int or None | 1 | limit this process's BLAS threads (None: leave alone) |
    | protocol | str or Protocol | "fair" | the tracking protocol: radii, fitness, first population, estimate, elitism, state carried between frames (``mocap_gym.problem.PROTOCOLS``) |

    ## Version History
    * v0: initial version; ``protocol`` added (each frame's optimizer is built, and its
      estimate chosen, as the protocol says).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(
        self,
        sequences: str | Sequence | list = "builtin-small/S1_walking",
        optimizer: str = "cmaes",
        options: dict | None = None,
        hierarchical: bool = False,
        layout: str = "39",
        budget: int = 500,
        backend: str = "fast",
        resolution: tuple[int, int] | None = None,
        episode: str = "frame",
        reward: str = "final",
        model_subject: str = "sequence",
        blas_threads: int | None = 1,
        protocol: str | Protocol | None = None,
    ) -> None:
        if blas_threads is not None:
            # the optimizers' matrices are tiny (CMA-ES: D×D); BLAS threads only slow them down
            from threadpoolctl import threadpool_limits

            threadpool_limits(limits=int(blas_threads), user_api="blas")
        if episode not in ("frame", "sequence"):
            raise ValueError(f"episode must be 'frame' or 'sequence', got {episode!r}")
        if reward not in ("final", "shaped"):
            raise ValueError(f"reward must be 'final' or 'shaped', got {reward!r}")
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict of optimizer options, got {options!r}")
        if not isinstance(hierarchical, bool | np.bool_):
            raise ValueError(f"hierarchical must be True or False, got {hierarchical!r}")
        self.optimizer = optimizer
        self.options = dict(options or {})
        self.hierarchical = bool(hierarchical)
        self.budget = check_int("budget (evaluations per frame)", budget, 1)
        self.episode = episode
        self.reward_mode = reward
        self.protocol, args = problem_args(
            protocol,
            None,
            None,
            layout=layout,
            backend=backend,
            resolution=resolution,
            model_subject=model_subject,
        )
        self._init_sequences(sequences, args)
        self._solvers: dict[int, FrameSolver] = {}
        probe = self._solver(0).probe()  # validates the optimizer and its options now
        specs = probe.knob_specs()
        if not specs:
            raise ValueError(
                f"optimizer {optimizer!r} declares no knobs for a controller; choose one whose "
                "class declares `knobs` (the zoo's: apf, psapf, cmaes, de, de-rand-1-bin, pso)"
            )
        self.knobs = dict(specs)
        low = [k.low for k in self.knobs.values()]
        high = [k.high for k in self.knobs.values()]
        log = [k.scale == "log" for k in self.knobs.values()]
        if self.hierarchical:
            low, high, log = [*low, 0.0], [*high, 1.0], [*log, False]
        self.knob_names = (*self.knobs, *(("share",) if self.hierarchical else ()))
        self._low, self._high, self._log = np.array(low), np.array(high), np.array(log)
        self.action_space = spaces.Box(-1.0, 1.0, (len(low),), dtype=np.float64)
        self.observation_space = spaces.Box(0.0, 1.0, (len(FEATURES),), np.float64)
        self._done = True

    def _solver(self, i: int) -> FrameSolver:
        """The solver of sequence ``i``: builds each frame's optimizer as the protocol says."""
        if i not in self._solvers:
            name = f"h-{self.optimizer}" if self.hierarchical else self.optimizer
            self._solvers[i] = FrameSolver(
                self._sequence_problem(i), name, self.budget, self.protocol, self.options
            )
        return self._solvers[i]

    def _start_frame(self, frame: int, start: np.ndarray) -> None:
        self.solver = self._solver(self._seq_index)
        self.problem, self.opt = self.solver.begin(frame, start, self.np_random.spawn(1)[0])
        self._gen = np.array([self.problem.start_fitness])
        self._improvement = 0.0
        self._stagnation = 0

    def _obs(self) -> np.ndarray:
        p = self.problem
        best = min(p.best_fitness, p.start_fitness)
        steps = self.opt.n_steps if self.hierarchical else 0
        feats = np.array(
            [
                p.remaining / p.budget,
                best,
                self._gen.min(),
                self._gen.mean(),
                self._gen.std(),
                self._improvement,
                min(self._stagnation / 10.0, 1.0),
                min(self._spread(), 1.0),
                (self.opt.step / steps) if steps else 0.0,
                p.start_fitness,
            ]
        )
        return np.clip(np.nan_to_num(feats, nan=1.0, posinf=1.0, neginf=0.0), 0.0, 1.0)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        frame, start = self._choose_episode(options, advance=self.episode == "frame")
        seq = self.sequence_problem.sequence
        self._start_frame(frame, start)
        self._done = False
        self._errors: list[float] = []
        return self._obs(), {
            "frame": frame,
            "sequence": seq.name,
            "start_fitness": self.problem.start_fitness,
        }

    def _spread(self) -> float:
        """The search distribution's spread in box half-widths; a hierarchy between two steps
        has none (0), and reading it must not start the next step."""
        if self.hierarchical:
            return 0.0 if self.opt.inner is None else float(self.opt.inner.spread())
        return float(self.opt.spread())

    def knob_values(self, action: np.ndarray) -> np.ndarray:
        """Normalised actions in [-1, 1] (clipped) → knob values in natural units (a log-scale
        knob geometrically between its low and high)."""
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
        u = (a + 1.0) * 0.5
        lin = self._low + u * (self._high - self._low)
        with np.errstate(divide="ignore", invalid="ignore"):
            geo = self._low * (self._high / self._low) ** u
        return np.where(self._log, geo, lin)

    def _apply(self, action) -> bool:
        a = np.asarray(action) if not isinstance(action, dict | str | bytes) else None
        if a is None or a.dtype.kind not in "iuf":
            raise ValueError(
                f"action must be a real array of shape {self.action_space.shape} "
                f"({self.knob_names}), got {type(action).__name__}"
                + ("" if a is None else f" of dtype {a.dtype}")
            )
        a = a.astype(np.float64).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(
                f"action must have shape {self.action_space.shape} ({self.knob_names}), got {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a}")
        clipped = bool(np.any(np.abs(a) > 1.0))
        values = self.knob_values(a)
        if self.hierarchical and self.opt.inner is None and self.opt.step < self.opt.n_steps - 1:
            self.opt.set_share(float(values[-1]))
        for value, name in zip(values, self.knobs, strict=False):
            self.opt.set_knob(name, float(value))  # H-X: the running step's optimizer
        return clipped

    def step(self, action):
        if self._done:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        clipped = self._apply(action)
        p = self.problem
        before = min(p.best_fitness, p.start_fitness)
        x = self.opt.ask()
        f = p.evaluate(x)
        self.opt.tell(x, f)
        after = min(p.best_fitness, p.start_fitness)
        self._gen = np.where(np.isfinite(f), f, 1.0)
        self._improvement = before - after
        self._stagnation = 0 if after < before else self._stagnation + 1
        info: dict[str, Any] = {
            "frame": p.frame,
            "sequence": self.sequence_problem.sequence.name,
            "evaluations": p.evaluations,
            "best_fitness": after,
            "clipped": clipped,
            "knobs": dict(zip(self.knob_names, self.knob_values(action).tolist(), strict=True)),
        }
        reward = 0.0
        frame_done = self.solver.finished(p, self.opt)
        if self.reward_mode == "shaped":
            reward = info["reward_improvement"] = float(self._improvement)
        if frame_done:
            estimate, _ = self.solver.end(p, self.opt)
            info["error_mm"] = p.error_mm(estimate)
            info["frame_fitness"] = after
            self._errors.append(info["error_mm"])
            self._last = (self._seq_index, p.frame, estimate)
            if self.reward_mode == "final":
                reward = info["reward_final"] = -float(after)
            seq = self.sequence_problem.sequence
            if self.episode == "sequence" and p.frame + 1 < len(seq):
                self._start_frame(p.frame + 1, self.solver.predict(estimate))
            else:
                self._done = True
                info["mean_error_mm"] = (
                    float(np.nanmean(self._errors))
                    if np.isfinite(self._errors).any()
                    else float("nan")
                )
        elif self.reward_mode == "final":
            info["reward_final"] = 0.0
        return self._obs(), float(reward), False, self._done, info
