"""``mocap_gym/Frame-v0``: one frame of markerless motion capture as an ask/tell episode."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mocap_gym.datasets.sequence import Sequence
from mocap_gym.envs.episodes import SequenceEpisodes, check_int, problem_args
from mocap_gym.problem import FrameProblem, Protocol, elitist_estimate

OBSERVATION_KEYS = (
    "best_x",
    "best_fitness",
    "budget_left",
    "start_pose",
    "recent_x",
    "recent_fitness",
    "masks",
)
DEFAULT_OBSERVATION = ("best_x", "best_fitness", "budget_left")


class FrameEnv(SequenceEpisodes, gym.Env):
    """
    ## Description
    Markerless motion capture (Yeguas-Bolivar et al.): several calibrated cameras watch a person;
    an agent searches the joint angles of a 3D body model whose silhouettes best match the
    foreground masks. **One episode is one frame**: the agent proposes batches of candidate
    poses and receives their silhouette fitness (paper eq. 4–5, in [0, 1], lower is better)
    until the frame's evaluation budget is spent. Consecutive resets walk through the sequence,
    each frame starting from the previous frame's best pose, as a tracker does.

    ## Action Space
    ``Box(-1, 1, (batch_size, D), float64)``: a batch of candidates in the normalised search box
    around the start pose: ``pose = start + a · radius`` for the layout's DOF (the protocol's
    radii: 0.5 rad per rotation and 100 mm per translation unless set; paper §3.3). D is 28, 39
    or 51. Actions must
    lie in the box (values outside it, NaN or a wrong shape raise ``ValueError``). When fewer than
    ``batch_size`` evaluations remain, only the first rows are evaluated (``info["evaluated"]``).

    ## Observation Space
    A ``Dict`` with the keys chosen by ``observation`` (default ``best_x, best_fitness,
    budget_left``):

    | key | space | meaning |
    |---|---|---|
    | best_x | Box(-1, 1, (D,)) | best candidate so far (0 = the start pose before any) |
    | best_fitness | Box(0, 1, (1,)) | its fitness (the start pose's fitness before any) |
    | budget_left | Box(0, 1, (1,)) | fraction of the frame's budget left |
    | start_pose | Box((D,)) | the start pose's layout values (mm within ±1e5, angles wrapped to [-π, π)) |
    | recent_x | Box(-1, 1, (K, D)) | the last K evaluated candidates (0 where none yet) |
    | recent_fitness | Box(0, 1, (K,)) | their fitness (1 where none yet) |
    | masks | Box(0, 1, (V, h, w), uint8) | the frame's foreground masks, downsampled |

    Ground truth never enters the observation.

    ## Rewards
    The improvement of the best fitness: ``reward = best_before − best_after ≥ 0``, so an
    episode's return is ``f(start) − f(best)``. ``info["reward_improvement"]`` names the term.

    ## Starting State
    ``reset(seed, options)`` chooses ``sequence`` (a name or index of ``sequences``), ``frame``
    (default: the frame after the previous episode's, 0 at first) and ``start_pose``
    ((51,) full pose; default: the previous episode's best pose when the frame follows it, the
    sequence's ``initial_pose`` for frame 0, and the ground-truth pose of frame t−1 for a jump
    to frame t when it is known).

    ## Episode End
    Never terminated; truncated exactly when ``budget`` evaluations are spent. At truncation
    ``info`` adds ``error_mm`` (eq. 20, NaN on frames without valid ground truth) and
    ``best_pose``. Stepping after truncation raises.

    ## Arguments
    | parameter | type | default | meaning |
    |---|---|---|---|
    | sequences | str, Sequence or list | "builtin-small/S1_walking" | what to track: Sequences, or what a grid's ``sequences`` takes (a suite, "suite/sequence", a registered name, "package.module:function", a sequence folder) |
    | layout | str | "39" | DOF layout: "28", "39" or "51" |
    | budget | int | 500 | fitness evaluations per frame |
    | batch_size | int | 10 | candidates per step |
    | backend | str | "fast" | silhouette renderer |
    | resolution | (int, int) or None | None | (width, height) to work at; None: native |
    | model_subject | str | "sequence" | tracking body: the recorded subject's shape, or "model" |
    | protocol | str or Protocol | "fair" | the tracking protocol: radii, fitness, geometry, start-pose elitism (``mocap_gym.problem.PROTOCOLS``) |
    | translation_radius | float or None | None | search radius of the root translation, mm (None: the protocol's) |
    | rotation_radius | float or None | None | search radius of every rotation, rad (None: the protocol's) |
    | observation | tuple of str | see above | observation keys |
    | recent | int | 32 | K, candidates kept in ``recent_x`` |
    | mask_size | (int, int) | (32, 24) | (w, h) of the ``masks`` observation |

    ## Info
    ``fitness`` (batch_size,) each candidate's fitness (NaN for rows not evaluated),
    ``evaluated`` rows evaluated, ``best_fitness``, ``evaluations``, ``budget``, ``frame``,
    ``sequence``, ``start_fitness``, ``reward_improvement``; ``error_mm`` and ``best_pose`` at the
    episode's end only.

    ## Version History
    * v0: initial version; ``protocol`` added. The episode's best pose is the best evaluated,
      under :func:`~mocap_gym.problem.solver.elitist_estimate` (the trackers' rule: with
      ``elitism = "all"`` the start pose when it fits better); ``sequences`` takes what a grid
      takes (:mod:`mocap_gym.datasets.resolver`).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(
        self,
        sequences: str | Sequence | list = "builtin-small/S1_walking",
        layout: str = "39",
        budget: int = 500,
        batch_size: int = 10,
        backend: str = "fast",
        resolution: tuple[int, int] | None = None,
        model_subject: str = "sequence",
        translation_radius: float | None = None,
        rotation_radius: float | None = None,
        observation: tuple[str, ...] = DEFAULT_OBSERVATION,
        recent: int = 32,
        mask_size: tuple[int, int] = (32, 24),
        protocol: str | Protocol | None = None,
    ) -> None:
        self.budget = check_int("budget (evaluations per frame)", budget, 1)
        self.batch_size = check_int("batch_size", batch_size, 1)
        if isinstance(observation, str) or not isinstance(observation, tuple | list):
            raise ValueError(
                f"observation must be a tuple of keys among {OBSERVATION_KEYS}, got {observation!r}"
            )
        unknown = sorted(set(map(str, observation)) - set(OBSERVATION_KEYS))
        if unknown or not observation or not all(isinstance(k, str) for k in observation):
            raise ValueError(
                f"observation keys must be a non-empty subset of {OBSERVATION_KEYS}, got {observation}"
            )
        self.protocol, args = problem_args(
            protocol,
            rotation_radius,
            translation_radius,
            layout=layout,
            backend=backend,
            resolution=resolution,
            model_subject=model_subject,
        )
        self._init_sequences(sequences, args)
        self.observation_keys = tuple(observation)
        self.recent = check_int("recent", recent, 0)
        if isinstance(mask_size, str) or not hasattr(mask_size, "__len__") or len(mask_size) != 2:
            raise ValueError(f"mask_size must be (width, height) in pixels, got {mask_size!r}")
        self.mask_size = (
            check_int("mask_size width", mask_size[0], 1),
            check_int("mask_size height", mask_size[1], 1),
        )
        sp = self._sequence_problem(0)
        d = sp.layout.dim
        self.dim = d
        is_t = np.array([a.startswith("t") for _, a in sp.layout.dofs])
        self._pose_bound = np.where(is_t, 1e5, np.pi)
        self.action_space = spaces.Box(-1.0, 1.0, (self.batch_size, d), np.float64)
        v = sp.sequence.n_cameras
        w, h = self.mask_size
        all_spaces = {
            "best_x": spaces.Box(-1.0, 1.0, (d,), np.float64),
            "best_fitness": spaces.Box(0.0, 1.0, (1,), np.float64),
            "budget_left": spaces.Box(0.0, 1.0, (1,), np.float64),
            "start_pose": spaces.Box(-self._pose_bound, self._pose_bound, (d,), np.float64),
            "recent_x": spaces.Box(-1.0, 1.0, (self.recent, d), np.float64),
            "recent_fitness": spaces.Box(0.0, 1.0, (self.recent,), np.float64),
            "masks": spaces.Box(0, 1, (v, h, w), np.uint8),
        }
        self.observation_space = spaces.Dict({k: all_spaces[k] for k in self.observation_keys})
        self.problem: FrameProblem | None = None
        self._truncated = True

    # -- helpers -----------------------------------------------------------------------------
    def _obs(self) -> dict[str, np.ndarray]:
        p = self.problem
        assert p is not None
        out: dict[str, np.ndarray] = {}
        for k in self.observation_keys:
            if k == "best_x":
                out[k] = np.zeros(self.dim) if p.best_x is None else p.best_x.copy()
            elif k == "best_fitness":
                out[k] = np.array([min(p.best_fitness, p.start_fitness)])
            elif k == "budget_left":
                out[k] = np.array([p.remaining / p.budget])
            elif k == "start_pose":
                v = self.sequence_problem.layout.from_full(p.start_pose)
                rot = self._pose_bound == np.pi
                v[rot] = (v[rot] + np.pi) % (2 * np.pi) - np.pi
                out[k] = np.clip(v, -self._pose_bound, self._pose_bound)
            elif k == "recent_x":
                out[k] = self._recent_x.copy()
            elif k == "recent_fitness":
                out[k] = self._recent_f.copy()
            elif k == "masks":
                import cv2

                w, h = self.mask_size
                m = self.sequence_problem.foreground(p.frame).u8
                out[k] = np.stack(
                    [cv2.resize(mi * 255, (w, h), interpolation=cv2.INTER_AREA) >= 128 for mi in m]
                ).astype(np.uint8)
        return out

    def _info(self, fitness: np.ndarray | None = None, evaluated: int = 0, reward: float = 0.0):
        p = self.problem
        assert p is not None
        return {
            "fitness": np.full(self.batch_size, np.nan) if fitness is None else fitness,
            "evaluated": evaluated,
            "best_fitness": min(p.best_fitness, p.start_fitness),
            "evaluations": p.evaluations,
            "budget": p.budget,
            "frame": p.frame,
            "sequence": self.sequence_problem.sequence.name,
            "start_fitness": p.start_fitness,
            "reward_improvement": reward,
        }

    # -- Gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        frame, start = self._choose_episode(options)
        self.problem = self.sequence_problem.problem(frame, start, self.budget)
        self._recent_x = np.zeros((self.recent, self.dim))
        self._recent_f = np.ones(self.recent)
        self._truncated = False
        return self._obs(), self._info()

    def step(self, action):
        if self.problem is None or self._truncated:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        a = np.asarray(action) if not isinstance(action, dict | str | bytes) else None
        if a is None or a.dtype.kind not in "iuf":
            raise ValueError(
                f"action must be a real {self.action_space.shape} array of candidates, got "
                f"{type(action).__name__}" + ("" if a is None else f" of dtype {a.dtype}")
            )
        a = a.astype(np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        p = self.problem
        n = min(self.batch_size, p.remaining)
        before = min(p.best_fitness, p.start_fitness)
        a = p.check_candidates(a)  # the whole action must be valid, even the unused rows
        f = p.evaluate_checked(a[:n])
        after = min(p.best_fitness, p.start_fitness)
        reward = float(before - after)
        if self.recent and n:
            k = min(n, self.recent)
            self._recent_x = np.concatenate([self._recent_x[k:], a[n - k : n]])
            self._recent_f = np.concatenate([self._recent_f[k:], np.clip(f[n - k :], 0, 1)])
        fitness = np.full(self.batch_size, np.nan)
        fitness[:n] = f
        info = self._info(fitness, n, reward)
        self._truncated = p.remaining == 0
        if self._truncated:  # the estimate: the best evaluated, under FrameSolver's elitism
            best, _ = elitist_estimate(self.protocol, p, p.best_pose(), p.best_fitness)
            info["best_pose"] = best
            info["error_mm"] = p.error_mm(best)
            self._last = (self._seq_index, p.frame, best)
        return self._obs(), reward, False, self._truncated, info

    def __getstate__(self) -> dict:
        return self.__dict__.copy()
