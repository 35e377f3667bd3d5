"""Run a :class:`~mocap_gym.bench.grid.Grid` into a results folder that is never lost.

The results folder itself (its layout, ``grid.json``, reading the run files back) is
:mod:`mocap_gym.bench.results_folder` (import its names from there). Layout of a results
folder ``DIR``::

    DIR/grid.json             format version, context, the grid (JSON)
    DIR/bench.log             what happened, run by run (appended to by every invocation)
    DIR/runs/<run_id>.parquet one file per finished run (ok or failed), written atomically

**Rows.** One per (run, frame), the schema of :func:`mocap_gym.bench.schema.validate_results`:
``algorithm, options, layout, budget, sequence, seed, frame, error_mm, fitness, evaluations,
wall_s, run_id, status, traceback``, plus ``best_fitness`` (best fitness evaluated in the
frame), ``rng_seed`` (the seed given to the tracker) and ``sequence_ref`` (the grid's
reference of the sequence). A run that raises is one row with ``status="failed"``,
``frame=-1``, NaN measures and its traceback; the grid goes on.

**Never lost.** Each run's table is written by the driver as soon as it arrives, to a temporary
name in ``runs/`` then :func:`os.replace`-d onto ``<run_id>.parquet`` (atomic on POSIX), so a
``kill -9`` of the driver or a worker loses at most the runs in flight, and a half-written file
is never mistaken for a result (temporary files start with ``.`` and are swept at the next start).

**Resume is the default.** Running a grid into a folder that already holds results of the same
context (grid seed, backend, resolution, frames, model subject) skips every finished run: a
run's result does not depend on when, where or with what executor it ran, so resuming gives
the table a single uninterrupted run would have. Re-running a finished grid does nothing and
says so. Failed runs count as finished; ``retry_failed=True`` runs them again. ``resume=True``
only asserts that ``DIR`` already holds a grid (it is how ``run --resume --out DIR`` continues
the grid stored in ``DIR`` without naming it again). A folder written with another
:data:`~mocap_gym.bench.run_spec.FORMAT_VERSION`, with another context, or that is not empty and
holds no ``grid.json`` is refused before any run starts. Adding algorithms, budgets, sequences
or seeds to a grid and running it into the same folder runs only the new runs.

**Workers** keep the sequences and :class:`~mocap_gym.problem.frame.SequenceProblem` objects they
loaded (per process and thread, a small LRU), so a worker does not re-read a sequence for each
run.

Measured cost (fast renderer, built-in suite): see docs/bench.md.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import os
import threading
import time
import traceback
from collections import OrderedDict
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mocap_gym.bench.grid import Grid
from mocap_gym.bench.results_folder import (
    COLUMNS,
    GRID_JSON,
    LOG,
    RUNS,
    check_results_dir,
    code_version,
    read_grid_json,
    scan_results,
    statuses,
    write_grid_json,
    write_run,
)
from mocap_gym.bench.run_spec import GridError, RunSpec
from mocap_gym.datasets.resolver import load_source

__all__ = [
    "RunSummary",
    "cached_sequence_problem",
    "execute_run",
    "failed_table",
    "grid_from_dir",
    "run_grid",
]

log = logging.getLogger("mocap_gym.bench")

_PER_RUN = {"per_run": True}  # marks per-run log lines (the console shows only failures)


# --------------------------------------------------------------------------------------------
# Worker side
# --------------------------------------------------------------------------------------------
class _LRU:
    def __init__(self, size: int) -> None:
        self.size = size
        self.data: OrderedDict[Any, Any] = OrderedDict()

    def get(self, key: Any, make: Callable[[], Any]) -> Any:
        if key in self.data:
            self.data.move_to_end(key)
            return self.data[key]
        value = make()
        self.data[key] = value
        while len(self.data) > self.size:
            self.data.popitem(last=False)
        return value


_local = threading.local()  # per thread: a SequenceProblem caches the current frame's foreground


def _caches() -> tuple[_LRU, _LRU]:
    if not hasattr(_local, "sequences"):
        _local.sequences = _LRU(4)
        _local.sequence_problems = _LRU(8)
    return _local.sequences, _local.sequence_problems


def cached_sequence_problem(spec: RunSpec):
    """The :class:`~mocap_gym.problem.SequenceProblem` of ``spec`` under its protocol (cached
    in this thread)."""
    from mocap_gym.problem import sequence_problem

    sequences, problems = _caches()
    p = spec.protocol_object()
    key = (
        spec.source, spec.layout, spec.backend, spec.resolution, spec.model_subject,
        p.rotation_radius, p.translation_radius, p.fitness, p.geometry,
    )  # fmt: skip

    def make():
        seq = sequences.get(spec.source, lambda: load_source(spec.source))
        return sequence_problem(
            seq,
            p,
            layout=spec.layout,
            backend=spec.backend,
            resolution=spec.resolution,
            model_subject=spec.model_subject,
        )

    return problems.get(key, make)


def _base_columns(spec: RunSpec, n: int) -> dict[str, Any]:
    return {
        "algorithm": [spec.algorithm] * n,
        "options": [spec.options] * n,
        "layout": [spec.layout] * n,
        "budget": np.full(n, spec.budget, dtype=np.int64),
        "sequence": [spec.sequence] * n,
        "seed": np.full(n, spec.seed, dtype=np.int64),
    }


def failed_table(spec: RunSpec, tb: str, wall_s: float = float("nan")) -> pd.DataFrame:
    """The single row of a failed run."""
    df = pd.DataFrame(
        {
            **_base_columns(spec, 1),
            "frame": np.array([-1], dtype=np.int64),
            "error_mm": [np.nan],
            "fitness": [np.nan],
            "evaluations": np.array([0], dtype=np.int64),
            "wall_s": [float(wall_s)],
            "run_id": [spec.run_id],
            "status": ["failed"],
            "traceback": [tb],
            "best_fitness": [np.nan],
            "rng_seed": np.array([spec.rng_seed], dtype=np.int64),
            "sequence_ref": [spec.sequence_ref],
            "protocol": [spec.protocol],
        }
    )
    return df[list(COLUMNS)]


def execute_run(spec: RunSpec, progress: bool = False) -> pd.DataFrame:
    """Run one tracking run; its per-frame table (or the failed row, with the traceback)."""
    from mocap_gym.tracking.tracker import track

    t0 = time.perf_counter()
    try:
        sp = cached_sequence_problem(spec)
        res = track(
            sp,
            spec.optimizer,
            json.loads(spec.options),
            protocol=spec.protocol_object(),
            layout=spec.layout,
            budget=spec.budget,
            hierarchy="paper" if spec.hierarchical else None,
            seed=spec.rng_seed,
            frames=None if spec.frames is None else slice(*spec.frames),
            progress=progress,
            record=spec.trace_dir is not None,
        )
        if spec.trace_dir is not None:
            _write_trace(Path(spec.trace_dir), spec, res)
    except Exception:
        return failed_table(spec, traceback.format_exc(), time.perf_counter() - t0)
    n = len(res.frames)
    df = pd.DataFrame(
        {
            **_base_columns(spec, n),
            "frame": np.asarray(res.frames, dtype=np.int64),
            "error_mm": np.asarray(res.error_mm, dtype=np.float64),
            "fitness": np.asarray(res.fitness, dtype=np.float64),
            "evaluations": np.asarray(res.evaluations, dtype=np.int64),
            "wall_s": np.asarray(res.wall_s, dtype=np.float64),
            "run_id": [spec.run_id] * n,
            "status": ["ok"] * n,
            "traceback": [""] * n,
            "best_fitness": np.asarray(res.best_fitness, dtype=np.float64),
            "rng_seed": np.full(n, spec.rng_seed, dtype=np.int64),
            "sequence_ref": [spec.sequence_ref] * n,
            "protocol": [spec.protocol] * n,
        }
    )
    return df[list(COLUMNS)]


# --------------------------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass
class RunSummary:
    """What :func:`run_grid` did."""

    out: Path
    total: int  # runs in the grid
    skipped: int  # already in the folder
    completed: int  # run now, ok
    failed: int  # run now, failed
    wall_s: float
    executor: str

    @property
    def nothing_to_do(self) -> bool:
        return self.completed + self.failed == 0

    def message(self) -> str:
        if self.nothing_to_do:
            return (
                f"all {self.total} runs of the grid are already in {self.out}: nothing to do "
                f"(report it: python -m mocap_gym.bench report {self.out})"
            )
        return (
            f"{self.completed + self.failed} run(s) in {self.wall_s:.1f} s on {self.executor}: "
            f"{self.completed} ok, {self.failed} failed; {self.skipped} were already there; "
            f"results in {self.out}"
        )


@contextlib.contextmanager
def _file_log(out: Path):
    handler = logging.FileHandler(out / LOG, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    handler.setLevel(logging.INFO)
    log.addHandler(handler)
    old = log.level
    if log.level == logging.NOTSET or log.level > logging.INFO:
        log.setLevel(logging.INFO)
    try:
        yield
    finally:
        log.removeHandler(handler)
        handler.close()
        log.setLevel(old)


def _sweep_temporaries(out: Path) -> None:
    runs = out / RUNS
    if runs.is_dir():
        for p in runs.glob(".*.tmp"):
            log.warning("removing the partial file %s of an interrupted write", p.name)
            p.unlink(missing_ok=True)


def run_grid(
    grid: Grid,
    out: str | os.PathLike[str],
    executor: str | Any = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    retry_failed: bool = False,
    progress: bool = True,
    executor_options: dict[str, Any] | None = None,
) -> RunSummary:
    """Run every run of ``grid`` not yet in ``out``; see the module docstring.

    ``executor``: ``"serial"``, ``"process"`` (default, ``workers`` processes, default all
    cores), ``"dask"`` (``scheduler`` address or an in-process LocalCluster), or an
    :class:`~mocap_gym.bench.executors.Executor` instance. Validation of the grid and of the
    folder happens before any run (GridError / ValueError).
    """
    from mocap_gym.bench.executors import Executor, make_executor

    out = Path(out)
    grid.validate()
    check_results_dir(out, grid, resume=resume)
    runs = grid.runs()
    if grid.anytime:
        runs = [dataclasses.replace(r, trace_dir=str(out / TRACES)) for r in runs]
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):  # cannot happen with a valid grid; cheap to check
        raise GridError(["two runs of the grid share a run id"], f"grid {grid.name!r}")
    out.mkdir(parents=True, exist_ok=True)
    (out / RUNS).mkdir(exist_ok=True)
    t_start = time.perf_counter()
    with _file_log(out):
        _sweep_temporaries(out)
        meta = read_grid_json(out)
        if meta is not None and meta.get("grid") != grid.to_dict():
            log.info("the grid differs from the one stored in %s; runs are matched by run id", out)
        code = code_version()
        if meta is not None and meta.get("code") not in (None, code):
            log.warning(
                "the code changed since %s was last written (%s there, %s here): finished runs "
                "are kept, so the folder may mix results of both; use a new --out for a clean "
                "comparison",
                out,
                meta.get("code"),
                code,
            )
        write_grid_json(out, grid, code)
        stored = scan_results(out)
        for line in stored.problems:
            log.warning("%s", line)
        done = statuses(stored.table)
        todo = [
            r for r in runs if r.run_id not in done or (retry_failed and done[r.run_id] == "failed")
        ]
        skipped = len(runs) - len(todo)
        size = grid.size()
        log.info(
            "grid %r: %d runs (%s); %d already in %s, %d to run",
            grid.name,
            len(runs),
            " x ".join(f"{v} {k}" for k, v in size.items() if k != "runs"),
            skipped,
            out,
            len(todo),
        )
        if not todo:
            if grid.anytime:
                write_anytime(out, grid)
            summary = RunSummary(out, len(runs), skipped, 0, 0, 0.0, "none")
            log.info(summary.message(), extra=_PER_RUN)
            return summary
        ex = (
            executor
            if isinstance(executor, Executor)
            else make_executor(executor, workers, scheduler, **(executor_options or {}))
        )
        completed = failed = 0
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(todo), desc=f"grid {grid.name}", unit="run", smoothing=0.05)
        try:
            log.info("executor: %s; code: %s", ex.describe(), code)
            fn: Callable[[RunSpec], pd.DataFrame] = (
                partial(execute_run, progress=progress) if ex.name == "serial" else execute_run
            )
            for spec, df, err in ex.map_unordered(fn, todo):
                if err is not None:
                    df = failed_table(spec, err)
                write_run(out, spec.run_id, df)
                if (df["status"] == "failed").any():
                    failed += 1
                    tb = str(df["traceback"].iloc[0]).strip()
                    log.error(
                        "run %s (%s) FAILED:\n%s", spec.run_id, spec.label(), tb, extra=_PER_RUN
                    )
                else:
                    completed += 1
                    err_mm = df["error_mm"].to_numpy()
                    mean = float(np.nanmean(err_mm)) if np.isfinite(err_mm).any() else float("nan")
                    log.info(
                        "run %s (%s): %d frames, mean error %.1f mm, %.2f s",
                        spec.run_id,
                        spec.label(),
                        len(df),
                        mean,
                        float(df["wall_s"].sum()),
                        extra=_PER_RUN,
                    )
                if bar is not None:
                    bar.set_postfix(ok=completed, failed=failed, refresh=False)
                    bar.update()
        finally:
            if bar is not None:
                bar.close()
            if not isinstance(executor, Executor):
                ex.close()
        if grid.anytime:
            write_anytime(out, grid)
        summary = RunSummary(
            out, len(runs), skipped, completed, failed, time.perf_counter() - t_start, ex.describe()
        )
        log.info(summary.message(), extra=_PER_RUN)  # the console gets it from the caller
        return summary


#: Sub-folder of a results folder where workers leave each run's evaluations (anytime logs).
TRACES = "traces"


def _write_trace(folder: Path, spec: RunSpec, res) -> None:
    """Every evaluation of the run's frames, ``folder/<run_id>.npz`` (written atomically)."""
    folder.mkdir(parents=True, exist_ok=True)
    frames = np.asarray(res.frames, dtype=np.int64)
    counts = np.array([len(f) for f, _ in res.traces], dtype=np.int64)
    fit = np.concatenate([f for f, _ in res.traces]) if len(counts) else np.zeros(0)
    err = np.concatenate([e for _, e in res.traces]) if len(counts) else np.zeros(0)
    tmp = folder / f".{spec.run_id}.{os.getpid()}.npz"
    np.savez_compressed(tmp, frames=frames, counts=counts, fitness=fit, error_mm=err)
    os.replace(tmp, folder / f"{spec.run_id}.npz")


def write_anytime(out: str | os.PathLike[str], grid: Grid) -> Path | None:
    """Gather the traces the runs of ``grid`` left in ``out/traces`` into IOHprofiler logs in
    ``out/anytime`` (:func:`mocap_gym.bench.anytime.write_ioh`); None if there are none."""
    from mocap_gym.bench.anytime import AnytimeRun, FrameTrace, write_ioh

    out = Path(out)
    runs = []
    for spec in grid.runs():
        path = out / TRACES / f"{spec.run_id}.npz"
        if not path.is_file():
            continue  # failed, or not run with anytime logs
        with np.load(path) as z:
            bounds = np.concatenate([[0], np.cumsum(z["counts"])])
            traces = tuple(
                FrameTrace(int(t), z["fitness"][a:b], z["error_mm"][a:b])
                for t, a, b in zip(z["frames"], bounds[:-1], bounds[1:], strict=True)
                if b > a
            )
        if traces:
            runs.append(
                AnytimeRun(
                    algorithm=spec.algorithm, layout=spec.layout, budget=spec.budget,
                    sequence=spec.sequence, seed=spec.seed, traces=traces,
                    protocol=spec.protocol, options=spec.options,
                )
            )  # fmt: skip
    if not runs:
        return None
    return write_ioh(runs, out / "anytime")


def grid_from_dir(out: str | os.PathLike[str]) -> Grid:
    """The grid stored in ``out/grid.json`` (for ``run --resume --out DIR``)."""
    meta = check_results_dir(out, None, resume=True)
    if meta is None:  # pragma: no cover - check_results_dir raised already
        raise ValueError(f"{out} holds no {GRID_JSON}")
    return Grid.from_dict(meta["grid"], source=f"{out}/{GRID_JSON}")
