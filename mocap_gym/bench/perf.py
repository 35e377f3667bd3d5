"""``python -m mocap_gym.bench perf``: evaluations per second of the whole fitness, per backend.

What is timed is the path the environment takes for one batch of candidates
(:meth:`mocap_gym.problem.frame.SequenceProblem.score`): the renderer's
:meth:`~mocap_gym.rendering.base.SilhouetteRenderer.fitness`, i.e. its counts (validation,
forward kinematics, posing or skinning, projection, rasterisation and reduction to ``|M|``,
``|M ∧ F|``) followed by the paper's eq. 4–5 and the mean over cameras (the fast backend does
both in one compiled call; the others use :func:`mocap_gym.fitness.fitness_from_counts`), for a
batch of candidate poses against one frame's foreground, on **one core** (numba and BLAS
limited to one thread). Grid: backends × geometries × image sizes (640×480, 320×240) × batch
sizes (1, 64), the default 4-camera rig. The fast backend is measured with both of its
geometries (``parts``, the rigid hulls, and ``skinned``, the decimated skinned mesh), in the
same run; ``cv2`` and ``pyrender`` with ``parts``.

Workload: candidates are random poses around a standing pose (angles ± N(0, 0.1 rad), root
± N(0, 30 mm)), evaluated against a *real* foreground: the fast backend's silhouettes of a nearby
pose (angles + N(0, 0.05 rad)), so model and mask overlap as in tracking. The foreground's
per-frame precomputation (|F|, row prefix sums) happens once, outside the timing, as in tracking.

Timing: one warm-up call (numba compilation, GL start-up) outside the timing, then ``repeats``
timed calls; the median wall-clock time per evaluation is reported (and the median thread CPU
time, which is robust to other processes on a shared machine). The cells of one size and batch
are timed interleaved (round robin), so that a change of machine load hits all of them alike.
Ratios are of ``ms_per_eval`` measured in the same run: ``vs_parts`` is the time over that of
the fast backend's ``parts`` geometry (> 1: slower), ``speedup_vs_pyrender`` and
``speedup_vs_cv2`` are the times of ``pyrender`` and of ``cv2`` (the simple numpy/OpenCV
baseline of :class:`mocap_gym.rendering._reference.Cv2HullRenderer`) over this one.

For the fast backend the pieces are timed as well, per geometry: FK alone (with skinning and the
face planes for ``skinned``), + posing / facing, + contour extraction, projection and scan
conversion (into span bits for ``parts``), and the whole kernel (+ counting: popcounts for
``parts``, the winding sweep for ``skinned``).

Then the tracking loop (:mod:`mocap_gym.bench.perf_tracking`): per algorithm and budget, the ms
a frame takes, the ms of it spent in the fitness, and their ratio, measured in the same run
(``--no-tracking`` skips it, ``--tracking-only`` runs only it).

``--json FILE`` writes a list of records: the fitness grid's with ``section = "fitness"`` and
the keys ``backend, geometry, width, height, cameras, batch, ms_per_eval, evals_per_s,
cpu_ms_per_eval, repeats, vs_parts, speedup_vs_pyrender, speedup_vs_cv2, note``, then the
tracking loop's with ``section = "tracking"`` (:class:`~mocap_gym.bench.perf_tracking.TrackingRecord`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from mocap_gym.bench.perf_tracking import ALGORITHMS, SEQUENCE, format_tracking, run_tracking

DEFAULT_BACKENDS = ("fast", "cv2", "pyrender")
#: Geometries measured per backend (the fast backend draws both; the others the hulls).
GEOMETRIES = {"fast": ("parts", "skinned")}
SIZES = ((640, 480), (320, 240))
BATCHES = (1, 64)


@dataclass
class Record:
    backend: str
    geometry: str
    width: int
    height: int
    cameras: int
    batch: int
    ms_per_eval: float | None
    evals_per_s: float | None
    cpu_ms_per_eval: float | None = None
    repeats: int = 0
    vs_parts: float | None = None
    speedup_vs_pyrender: float | None = None
    speedup_vs_cv2: float | None = None
    note: str = ""
    section: str = "fitness"


def limit_threads() -> Any:
    """One thread for numba, BLAS and OpenCV; returns the threadpoolctl limiter (keep it alive)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    limiter = None
    try:
        from threadpoolctl import threadpool_limits

        limiter = threadpool_limits(limits=1)
    except ImportError:  # optional: the environment variables above still apply to new pools
        limiter = None
    import numba

    numba.set_num_threads(1)
    import cv2

    cv2.setNumThreads(1)
    return limiter


def workload(body, batch: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(batch, 51) candidate poses around a standing pose, and the (51,) foreground pose."""
    rng = np.random.default_rng(seed)
    base = body.rest_pose()
    truth = base.copy()
    truth[3:] += rng.normal(0.0, 0.05, truth.shape[0] - 3)
    poses = np.tile(base, (batch, 1))
    poses[:, 3:] += rng.normal(0.0, 0.1, (batch, poses.shape[1] - 3))
    poses[:, :3] += rng.normal(0.0, 30.0, (batch, 3))
    return poses, truth


def _time(fn, repeats: int, min_time: float = 0.0) -> tuple[float, float]:
    """Median wall and thread-CPU seconds of ``fn()`` over ``repeats`` calls (at least min_time)."""
    wall, cpu = _time_many([fn], repeats, min_time)[0]
    return wall, cpu


def _time_many(fns: list, repeats: int, min_time: float = 0.0) -> list[tuple[float, float]]:
    """Median wall and thread-CPU seconds per function, the functions called in turn.

    Each round calls every function once; rounds repeat until each ran ``repeats`` times and at
    least ``min_time`` seconds have passed (at most ``50 * repeats`` rounds).
    """
    wall: list[list[float]] = [[] for _ in fns]
    cpu: list[list[float]] = [[] for _ in fns]
    t_start = time.perf_counter()
    i = 0
    while i < repeats or time.perf_counter() - t_start < min_time:
        for k, fn in enumerate(fns):
            w0, c0 = time.perf_counter(), time.thread_time()
            fn()
            cpu[k].append(time.thread_time() - c0)
            wall[k].append(time.perf_counter() - w0)
        i += 1
        if i >= 50 * repeats:
            break
    return [(statistics.median(w), statistics.median(c)) for w, c in zip(wall, cpu, strict=True)]


def _make(backend: str, geometry: str, rig, body):
    if backend == "cv2":
        from mocap_gym.rendering._reference import Cv2HullRenderer

        return Cv2HullRenderer(rig, body)
    from mocap_gym.rendering import make_renderer

    return make_renderer(backend, rig, body, geometry)


def env_fitness(renderer, poses: np.ndarray, fg) -> np.ndarray:
    """The fitness (N,) as the environment computes it (``SequenceProblem.score``): the
    renderer's ``fitness``, i.e. its counts, then eq. 4–5 and the mean over cameras."""
    return renderer.fitness(poses, fg)


def run_perf(
    backends: tuple[str, ...] = DEFAULT_BACKENDS,
    repeats: int = 20,
    quick: bool = False,
    seed: int = 0,
    pieces: bool = True,
) -> tuple[list[Record], list[dict[str, Any]]]:
    """Run the grid; returns the records and the fast backend's per-piece timings."""
    from mocap_gym.body.mesh import load_body
    from mocap_gym.cameras.default import default_rig
    from mocap_gym.rendering.fast import FastRenderer
    from mocap_gym.rendering.foreground import Foreground

    body = load_body("model")
    records: list[Record] = []
    piece_rows: list[dict[str, Any]] = []
    sizes = SIZES[:1] if quick else SIZES
    for width, height in sizes:
        rig = default_rig(width, height)
        fast = FastRenderer(rig, body)
        for batch in BATCHES:
            poses, truth = workload(body, batch, seed)
            fg = Foreground(fast.render(truth[None])[0])
            fg.row_prefix  # noqa: B018 - per-frame precomputation, outside the timing
            cells = [(b, g) for b in backends for g in GEOMETRIES.get(b, ("parts",))]
            for slow in (False, True):  # fast cells interleaved, then the slow ones
                group, renderers = [], []
                for backend, geometry in cells:
                    if (backend in ("pyrender", "cv2")) != slow:
                        continue
                    rec = Record(backend, geometry, width, height, len(rig), batch, None, None)
                    records.append(rec)
                    try:
                        r = (
                            fast
                            if (backend, geometry) == ("fast", "parts")
                            else _make(backend, geometry, rig, body)
                        )
                    except (ImportError, OSError, RuntimeError, ValueError) as exc:
                        rec.note = f"unavailable: {type(exc).__name__}: {exc}".splitlines()[0]
                        rec.note = rec.note[:160]
                        continue
                    env_fitness(r, poses, fg)  # warm-up: compilation, GL start-up
                    group.append(rec)
                    renderers.append(r)
                try:
                    n_rep = max(3, repeats // (5 if slow else 1)) if not quick else 3
                    fns = [lambda r=r, p=poses, f=fg: env_fitness(r, p, f) for r in renderers]
                    times = _time_many(fns, n_rep, 0.0 if slow else 0.2) if fns else []
                    for rec, (wall, cpu) in zip(group, times, strict=True):
                        rec.ms_per_eval = 1e3 * wall / batch
                        rec.cpu_ms_per_eval = 1e3 * cpu / batch
                        rec.evals_per_s = batch / wall
                        rec.repeats = n_rep
                finally:
                    for r in renderers:
                        if r is not fast:
                            r.close()
            if pieces and "fast" in backends:
                for geometry in GEOMETRIES["fast"]:
                    r = fast if geometry == "parts" else FastRenderer(rig, body, geometry)
                    piece_rows.append(
                        _pieces(r, body, poses, fg, repeats, width, height, batch, geometry)
                    )
    _speedups(records)
    return records, piece_rows


def _pieces(fast, body, poses, fg, repeats, width, height, batch, geometry) -> dict[str, Any]:
    """Cumulative stage times of the fast kernel, ms per evaluation."""
    from mocap_gym.rendering import _fast_kernels as K

    row: dict[str, Any] = {"width": width, "height": height, "batch": batch, "geometry": geometry}
    row["numpy_fk"] = 1e3 * _time(lambda: body.forward(poses), repeats)[0] / batch
    for name, stage in (
        ("fk", K.STAGE_FK),
        ("+pose_contour_project", K.STAGE_PROJECT),
        ("+scan", K.STAGE_RASTER),
        ("+count", K.STAGE_ALL),
    ):
        fast.counts(poses, fg, _upto=stage)
        row[name] = (
            1e3 * _time(lambda s=stage: fast.counts(poses, fg, _upto=s), repeats, 0.1)[0] / batch
        )
    row["fitness_total"] = (
        1e3 * _time(lambda: env_fitness(fast, poses, fg), repeats, 0.1)[0] / batch
    )
    return row


def _speedups(records: list[Record]) -> None:
    ref = {
        (r.backend, r.geometry, r.width, r.height, r.batch): r.ms_per_eval
        for r in records
        if r.ms_per_eval is not None
    }
    for r in records:
        if r.ms_per_eval is None:
            continue
        parts = ref.get(("fast", "parts", r.width, r.height, r.batch))
        if parts is not None:
            r.vs_parts = r.ms_per_eval / parts
        for base, attr in (("pyrender", "speedup_vs_pyrender"), ("cv2", "speedup_vs_cv2")):
            b = ref.get((base, "parts", r.width, r.height, r.batch))
            if b is not None:
                setattr(r, attr, b / r.ms_per_eval)


def _fmt(x: float | None, spec: str) -> str:
    return "—" if x is None else format(x, spec)


def format_table(records: list[Record], piece_rows: list[dict[str, Any]]) -> str:
    head = (
        f"{'backend':<9} {'geometry':<8} {'size':>8} {'cams':>4} {'batch':>5} {'ms/eval':>9} "
        f"{'cpu ms':>8} {'evals/s':>9} {'vs parts':>8} {'vs pyrender':>11} {'vs cv2':>8}  note"
    )
    lines = [head, "-" * len(head)]
    for r in records:
        lines.append(
            f"{r.backend:<9} {r.geometry:<8} {f'{r.width}x{r.height}':>8} {r.cameras:>4} "
            f"{r.batch:>5} {_fmt(r.ms_per_eval, '9.4f')} {_fmt(r.cpu_ms_per_eval, '8.4f')} "
            f"{_fmt(r.evals_per_s, '9.0f')} "
            f"{_fmt(r.vs_parts, '7.2f') + 'x' if r.vs_parts else '—':>8} "
            f"{_fmt(r.speedup_vs_pyrender, '10.0f') + 'x' if r.speedup_vs_pyrender else '—':>11} "
            f"{_fmt(r.speedup_vs_cv2, '7.1f') + 'x' if r.speedup_vs_cv2 else '—':>8}  {r.note}"
        )
    if piece_rows:
        keys = [
            "numpy_fk",
            "fk",
            "+pose_contour_project",
            "+scan",
            "+count",
            "fitness_total",
        ]
        lines += ["", "fast backend, where the time goes (ms per evaluation, cumulative stages):"]
        lines.append(
            f"{'geometry':<8} {'size':>8} {'batch':>5} " + " ".join(f"{k:>21}" for k in keys)
        )
        for p in piece_rows:
            lines.append(
                f"{p['geometry']:<8} {'{}x{}'.format(p['width'], p['height']):>8} "
                f"{p['batch']:>5} " + " ".join(f"{p[k]:21.4f}" for k in keys)
            )
        lines.append(
            "(numpy_fk: the skeleton's numpy FK, for comparison; the kernel has its own. "
            "For skinned, fk includes skinning and face planes, +pose_contour_project the "
            "facing, +scan everything but writing the counts. fitness_total - count = "
            "Python overhead and the fitness formula.)"
        )
    return "\n".join(lines)


def register_perf(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "perf",
        help="evaluations per second of the whole fitness, per backend (one core)",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "--backends",
        default=",".join(DEFAULT_BACKENDS),
        help=f"comma-separated backends (default {','.join(DEFAULT_BACKENDS)}; "
        "'cv2' is the numpy/OpenCV baseline)",
    )
    p.add_argument("--repeats", type=int, default=20, help="timed calls per cell (default 20)")
    p.add_argument("--quick", action="store_true", help="640x480 only, 3 repeats")
    p.add_argument("--seed", type=int, default=0, help="workload seed (default 0)")
    p.add_argument("--no-pieces", action="store_true", help="skip the per-stage breakdown")
    p.add_argument("--json", metavar="FILE", help="write the records as a JSON list")
    p.add_argument("--no-tracking", action="store_true", help="skip the tracking-loop section")
    p.add_argument("--tracking-only", action="store_true", help="only the tracking-loop section")
    p.add_argument(
        "--track-frames", type=int, default=10, help="frames timed per track (default 10)"
    )
    p.add_argument(
        "--track-budgets", default="500,1500", help="evaluations per frame (default 500,1500)"
    )
    p.add_argument(
        "--track-algorithms",
        default=",".join(ALGORITHMS),
        help=f"comma-separated algorithms (default the paper's 8: {','.join(ALGORITHMS)})",
    )
    p.add_argument(
        "--track-sequence", default=SEQUENCE, help=f"sequence to track (default {SEQUENCE})"
    )
    p.set_defaults(func=cmd_perf)
    return p


def _tracking_args(args: argparse.Namespace) -> tuple[tuple[str, ...], tuple[int, ...]]:
    """The tracking section's algorithms and budgets; ValueError for bad ones."""
    import optimizers
    from mocap_gym.problem.algorithm import parse_algorithm

    if args.no_tracking and args.tracking_only:
        raise ValueError("--no-tracking and --tracking-only exclude each other")
    if isinstance(args.track_frames, bool) or args.track_frames < 1:
        raise ValueError(f"--track-frames must be an int >= 1, got {args.track_frames}")
    algorithms = tuple(a.strip() for a in args.track_algorithms.split(",") if a.strip())
    if not algorithms:
        raise ValueError("--track-algorithms must name at least one algorithm")
    for a in algorithms:
        if parse_algorithm(a, None).base not in optimizers.names():
            raise ValueError(f"--track-algorithms: unknown algorithm {a!r}")
    if not args.no_tracking:
        from mocap_gym.datasets.resolver import expand_sequence

        found, problem = expand_sequence(args.track_sequence)
        if problem is not None:
            raise ValueError(f"--track-sequence: {problem}")
        if len(found) != 1:
            raise ValueError(
                f"--track-sequence must name one sequence, {args.track_sequence!r} names "
                f"{len(found)}"
            )
    budgets = []
    for b in args.track_budgets.split(","):
        try:
            v = int(b)
        except ValueError:
            v = 0
        if v < 1 or str(v) != b.strip():
            raise ValueError(
                f"--track-budgets must be comma-separated ints >= 1, got {args.track_budgets!r}"
            )
        budgets.append(v)
    return algorithms, tuple(budgets)


def cmd_perf(args: argparse.Namespace) -> int:
    backends = tuple(b.strip() for b in args.backends.split(",") if b.strip())
    if args.repeats < 1:
        print(f"error: --repeats must be >= 1, got {args.repeats}", file=sys.stderr)
        return 2
    from mocap_gym.rendering import backends as registered

    known = (*registered(), "cv2")
    unknown = [b for b in backends if b not in known]
    if unknown:
        print(f"error: unknown backends {unknown}; available: {list(known)}", file=sys.stderr)
        return 2
    try:
        algorithms, budgets = _tracking_args(args)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    _limiter = limit_threads()
    print(
        f"mocap_gym perf: the env's fitness path (the renderer's fitness: counts + eq. 4-5), "
        f"one core; "
        f"{platform.processor() or platform.machine()}, python {platform.python_version()}, "
        f"numpy {np.__version__}"
    )
    out: list[dict[str, Any]] = []
    if not args.tracking_only:
        records, piece_rows = run_perf(
            backends,
            repeats=args.repeats,
            quick=args.quick,
            seed=args.seed,
            pieces=not args.no_pieces,
        )
        print(format_table(records, piece_rows))
        out += [asdict(r) for r in records]
    if not args.no_tracking:
        try:
            tracking = run_tracking(
                algorithms, budgets, frames=args.track_frames, sequence=args.track_sequence
            )
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print()
        print(format_tracking(tracking))
        out += [asdict(r) for r in tracking]
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=1)
        print(f"wrote {args.json}")
    del _limiter
    return 0
