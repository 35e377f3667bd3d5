"""The tracking section of ``python -m mocap_gym.bench perf``: what a frame costs beyond its fitness.

For each of the paper's 8 algorithms (holistic and hierarchical) a short track is run on one
core (numba, BLAS and OpenCV at one thread; :func:`mocap_gym.bench.perf.limit_threads`): the
frames ``1 .. frames`` of a sequence (default ``builtin-small/S1_walking``, 39 DOF, protocol
``fair``), at each budget (default 500 and 1500 evaluations a frame), after a warm-up track of
frames 0–1 (compilation, pycma's strategy templates). Two clocks run over the same track: the
whole :func:`mocap_gym.track` call (wall and process CPU), and the time spent inside
:meth:`mocap_gym.problem.SequenceProblem.score`, the fitness (counts and eq. 4–5) of every
evaluation of those frames. ``ratio`` is the first over the second: 1 would mean a frame costs
nothing but its fitness evaluations; what is above it is the optimizer, the ask/tell
bookkeeping, the frame's set-up (its masks read from the sequence) and the estimate. Both are
measured in the same run, so the ratio does not depend on the machine's speed.

Records (``--json``) carry ``section = "tracking"`` and the keys of :class:`TrackingRecord`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

#: The paper's 8 algorithms, holistic and hierarchical (SPEC §6).
ALGORITHMS = ("apf", "psapf", "cmaes", "de", "pso", "h-cmaes", "h-de", "h-pso")
BUDGETS = (500, 1500)
SEQUENCE = "builtin-small/S1_walking"


@dataclass
class TrackingRecord:
    algorithm: str
    sequence: str
    layout: str
    protocol: str
    budget: int
    frames: int
    ms_per_frame: float | None = None
    cpu_ms_per_frame: float | None = None
    fitness_ms_per_frame: float | None = None
    ratio: float | None = None
    evaluations_per_frame: float | None = None
    fitness_ms_per_eval: float | None = None
    mean_error_mm: float | None = None
    note: str = ""
    section: str = "tracking"


class _ScoreClock:
    """Wraps a SequenceProblem's ``score`` and adds up the wall time spent inside it."""

    def __init__(self, sp) -> None:
        self.seconds = 0.0
        self._score = sp.score
        sp.score = self

    def __call__(self, full, fg):
        t0 = time.perf_counter()
        try:
            return self._score(full, fg)
        finally:
            self.seconds += time.perf_counter() - t0


def run_tracking(
    algorithms: tuple[str, ...] = ALGORITHMS,
    budgets: tuple[int, ...] = BUDGETS,
    frames: int = 10,
    sequence: str = SEQUENCE,
    layout: str = "39",
    protocol: str = "fair",
    seed: int = 0,
) -> list[TrackingRecord]:
    """Time a track per algorithm and budget (see the module docstring)."""
    from mocap_gym import get_sequence, track
    from mocap_gym.problem import sequence_problem

    if not isinstance(frames, int) or isinstance(frames, bool) or frames < 1:
        raise ValueError(f"frames must be an int >= 1 (frames timed per track), got {frames!r}")
    seq = get_sequence(sequence)
    if len(seq) < frames + 1:
        raise ValueError(
            f"{sequence!r} has {len(seq)} frames; timing frames 1..{frames} needs {frames + 1}"
        )
    records = []
    for budget in budgets:
        for algorithm in algorithms:
            rec = TrackingRecord(algorithm, sequence, layout, protocol, int(budget), frames)
            records.append(rec)
            sp = sequence_problem(seq, protocol, layout=layout)
            common = {"protocol": protocol, "layout": layout, "budget": int(budget), "seed": seed}
            track(sp, algorithm, frames=range(0, 2), **common)  # warm-up
            clock = _ScoreClock(sp)
            w0, c0 = time.perf_counter(), time.process_time()
            res = track(sp, algorithm, frames=range(1, frames + 1), **common)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            rec.ms_per_frame = 1e3 * wall / frames
            rec.cpu_ms_per_frame = 1e3 * cpu / frames
            rec.fitness_ms_per_frame = 1e3 * clock.seconds / frames
            rec.ratio = wall / clock.seconds if clock.seconds > 0 else None
            rec.evaluations_per_frame = float(res.evaluations.mean())
            rec.fitness_ms_per_eval = 1e3 * clock.seconds / float(res.evaluations.sum())
            rec.mean_error_mm = res.mean_error_mm
    return records


def format_tracking(records: list[TrackingRecord]) -> str:
    """The tracking table, one line per algorithm and budget."""
    if not records:
        return ""
    r0 = records[0]
    head = (
        f"{'algorithm':<9} {'budget':>6} {'ms/frame':>9} {'cpu ms':>8} {'fitness ms':>10} "
        f"{'ratio':>6} {'evals':>6} {'ms/eval':>8} {'error mm':>9}"
    )
    lines = [
        f"tracking loop: {r0.sequence}, {r0.layout} DOF, protocol {r0.protocol}, frames "
        f"1..{r0.frames}, one core; ratio = frame wall / wall inside the fitness",
        head,
        "-" * len(head),
    ]
    for r in records:
        if r.ms_per_frame is None:
            lines.append(f"{r.algorithm:<9} {r.budget:>6}  {r.note}")
            continue
        lines.append(
            f"{r.algorithm:<9} {r.budget:>6} {r.ms_per_frame:9.1f} {r.cpu_ms_per_frame:8.1f} "
            f"{r.fitness_ms_per_frame:10.1f} {r.ratio:6.2f} {r.evaluations_per_frame:6.0f} "
            f"{r.fitness_ms_per_eval:8.4f} {r.mean_error_mm:9.1f}"
        )
    return "\n".join(lines)
