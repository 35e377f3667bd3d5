"""Run a :class:`~mocap_gym.bench.grid.Grid` into a results folder that is never lost.

Layout of a results folder ``DIR``::

    DIR/grid.json             format version, context, the grid (JSON)
    DIR/bench.log             what happened, run by run (appended to by every invocation)
    DIR/runs/<run_id>.parquet one file per finished run (ok or failed), written atomically

**Rows.** One per (run, frame), the schema of :func:`mocap_gym.bench.stats.validate_results`:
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
:data:`~mocap_gym.bench.grid.FORMAT_VERSION`, with another context, or that is not empty and
holds no ``grid.json`` is refused before any run starts. Adding algorithms, budgets, sequences
or seeds to a grid and running it into the same folder runs only the new runs.

**Workers** keep the sequences and :class:`~mocap_gym.envs.problem.Tracking` objects they
loaded (per process and thread, a small LRU), so a worker does not re-read a sequence for each
run.

Measured cost (fast renderer, built-in suite): see the closing note of issue 5.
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
from datetime import datetime, timezone
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mocap_gym.bench.grid import FORMAT_VERSION, Grid, GridError, RunSpec, load_sequence
from mocap_gym.bench.schema import PROTOCOL, REQUIRED_COLUMNS, RUN_KEYS, results_problems

__all__ = [
    "COLUMNS",
    "RunSummary",
    "StoredResults",
    "cached_tracking",
    "check_results_dir",
    "execute_run",
    "failed_table",
    "finished_runs",
    "grid_from_dir",
    "load_results",
    "read_grid_json",
    "run_grid",
    "scan_results",
    "write_run",
]

log = logging.getLogger("mocap_gym.bench")

#: Columns of a results table, in order.
COLUMNS: tuple[str, ...] = (
    *REQUIRED_COLUMNS,
    "traceback",
    "best_fitness",
    "rng_seed",
    "sequence_ref",
    "protocol",
)
GRID_JSON = "grid.json"
RUNS = "runs"
LOG = "bench.log"
_FORMAT_NAME = "mocap_gym.bench results"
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


_local = threading.local()  # per thread: Tracking caches the current frame's foreground


def _caches() -> tuple[_LRU, _LRU]:
    if not hasattr(_local, "sequences"):
        _local.sequences = _LRU(4)
        _local.trackings = _LRU(8)
    return _local.sequences, _local.trackings


def cached_tracking(spec: RunSpec):
    """The :class:`~mocap_gym.problem.SequenceProblem` of ``spec`` under its protocol (cached
    in this thread)."""
    from mocap_gym.problem import sequence_problem

    sequences, trackings = _caches()
    p = spec.protocol_object()
    key = (
        spec.source, spec.layout, spec.backend, spec.resolution, spec.model_subject,
        p.rotation_radius, p.translation_radius, p.fitness, p.geometry,
    )  # fmt: skip

    def make():
        seq = sequences.get(spec.source, lambda: load_sequence(spec.source))
        return sequence_problem(
            seq,
            p,
            layout=spec.layout,
            backend=spec.backend,
            resolution=spec.resolution,
            model_subject=spec.model_subject,
        )

    return trackings.get(key, make)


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
        tracking = cached_tracking(spec)
        res = track(
            tracking,
            spec.optimizer,
            json.loads(spec.options),
            protocol=spec.protocol_object(),
            layout=spec.layout,
            budget=spec.budget,
            hierarchy="paper" if spec.hierarchical else None,
            seed=spec.rng_seed,
            frames=None if spec.frames is None else slice(*spec.frames),
            progress=progress,
        )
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
# Results folder
# --------------------------------------------------------------------------------------------
def read_grid_json(out: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The parsed ``out/grid.json``, or None when there is none.

    Raises:
        ValueError: the file is not readable JSON, or not the object this module writes (a
            JSON object whose ``context`` and ``grid`` are objects).
    """
    path = Path(out) / GRID_JSON
    if not path.is_file():
        return None
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path} is not readable JSON ({e}); is {out} a results folder?") from e
    if not isinstance(meta, dict):
        raise ValueError(
            f"{path} is malformed: expected a JSON object, got {type(meta).__name__}; "
            f"is {out} a results folder?"
        )
    if meta.get("format") == _FORMAT_NAME and meta.get("version") == FORMAT_VERSION:
        for key in ("context", "grid"):
            if not isinstance(meta.get(key), dict):
                raise ValueError(
                    f"{path} is malformed: {key!r} must be a JSON object, got "
                    f"{type(meta.get(key)).__name__}"
                )
    return meta


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def check_results_dir(
    out: str | os.PathLike[str], grid: Grid | None = None, resume: bool = False
) -> dict[str, Any] | None:
    """Refuse a folder this grid cannot write into; return its grid.json (None if new).

    Raises ValueError: ``out`` is a file; is not empty and holds no ``grid.json``; was written
    with another format version or another context than ``grid``; ``resume`` and no grid.json.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} is a file, not a folder")
    meta = read_grid_json(out)
    if meta is None:
        if out.is_dir() and any(out.iterdir()):
            raise ValueError(
                f"{str(out)!r} is not empty and holds no {GRID_JSON}: it is not a results folder. "
                "Give a new or empty folder to --out"
            )
        if resume and grid is None:
            raise ValueError(f"nothing to resume: {str(out)!r} holds no {GRID_JSON}")
        return None
    if meta.get("format") != _FORMAT_NAME or meta.get("version") != FORMAT_VERSION:
        raise ValueError(
            f"{str(out)!r} was written by an incompatible version of mocap_gym.bench "
            f"(format {meta.get('format')!r} version {meta.get('version')!r}, mocap_gym "
            f"{meta.get('mocap_gym')!r}); this one writes version {FORMAT_VERSION}. "
            "Write into a new folder, or run the version that wrote it"
        )
    if grid is not None:
        old, new = meta.get("context", {}), grid.context()
        diff = {k: (old.get(k), new[k]) for k in new if old.get(k) != new[k]}
        if diff:
            lines = ", ".join(f"{k}: {a!r} there, {b!r} here" for k, (a, b) in diff.items())
            raise ValueError(
                f"{str(out)!r} holds results of another grid context ({lines}); results of "
                "different contexts do not mix. Write into a new folder"
            )
    return meta


def code_version() -> dict[str, Any]:
    """The code that computes results: package version and, in a git checkout, the commit
    (``+dirty`` when mocap_gym/ or optimizers/ have uncommitted changes)."""
    import subprocess

    import mocap_gym

    out: dict[str, Any] = {"mocap_gym": mocap_gym.__version__, "git": None}
    root = Path(mocap_gym.__file__).resolve().parent.parent
    try:
        sha = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--", "mocap_gym", "optimizers"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return out  # not a git checkout (an installed package): the version says it all
    out["git"] = sha + ("+dirty" if dirty else "")
    return out


def _write_grid_json(out: Path, grid: Grid, code: dict[str, Any]) -> None:
    import mocap_gym

    meta = {
        "format": _FORMAT_NAME,
        "version": FORMAT_VERSION,
        "mocap_gym": mocap_gym.__version__,
        "code": code,
        "context": grid.context(),
        "grid": grid.to_dict(),
        "updated": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    _atomic_write_text(out / GRID_JSON, json.dumps(meta, indent=2, sort_keys=True) + "\n")


def write_run(out: str | os.PathLike[str], run_id: str, df: pd.DataFrame) -> Path:
    """Write one run's table atomically to ``out/runs/<run_id>.parquet``."""
    runs = Path(out) / RUNS
    runs.mkdir(parents=True, exist_ok=True)
    path = runs / f"{run_id}.parquet"
    tmp = runs / f".{run_id}.{os.getpid()}.tmp"
    df.to_parquet(tmp, index=False)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


@dataclasses.dataclass(frozen=True)
class StoredResults:
    """The runs stored in a results folder, as :func:`scan_results` found them.

    Attributes:
        table: every usable run, one row per (run, frame), sorted by run coordinates and frame.
        problems: one line per file left out and why (damaged, foreign, a duplicate).
    """

    table: pd.DataFrame
    problems: tuple[str, ...]


def scan_results(out: str | os.PathLike[str]) -> StoredResults:
    """Read every run file of ``out/runs`` and keep each run once.

    A run is identified by the ``run_id`` inside its file, not by the file's name. A file is
    left out, with a line in ``problems``, when it is not a readable Parquet file, lacks the
    results columns, holds other than one run, breaks the results schema
    (:func:`mocap_gym.bench.schema.results_problems`: negative or infinite errors, ...), or
    repeats a run already kept: a second file with the same run id, or a run of the same
    coordinates under another run id (of two files of one run, the one named after the run id
    inside it is kept, else the first by name). The data of every other file is used.
    """
    runs_dir = Path(out) / RUNS
    files = sorted(p for p in runs_dir.glob("*.parquet") if not p.name.startswith("."))
    if not files:
        return StoredResults(_empty_table(), ())
    df, problems = _read_files(files)
    if df.empty:
        return StoredResults(_empty_table(), tuple(problems))
    df, more = _one_run_per_file(df, files)
    problems += more
    df, more = _valid_files(df, files, across_rows=False)
    problems += more
    df, more = _one_copy_per_run(df, files)
    problems += more
    df, more = _valid_files(df, files, across_rows=True)  # e.g. a frame repeated in a file
    problems += more
    df = df.drop(columns="_file")
    if df.empty:
        return StoredResults(_empty_table(), tuple(problems))
    if "protocol" not in df.columns:  # results from before protocols were data
        df["protocol"] = "paper"
    df["protocol"] = df["protocol"].fillna("paper")
    keys = ["protocol", "algorithm", "options", "layout", "budget", "sequence", "seed", "frame"]
    df = df.sort_values(keys, kind="stable").reset_index(drop=True)
    return StoredResults(df, tuple(problems))


def _empty_table() -> pd.DataFrame:
    return pd.DataFrame({c: pd.Series(dtype=object) for c in COLUMNS})


def _rel(path: Path) -> str:
    return f"{path.parent.name}/{path.name}"


def _read_files(files: list[Path]) -> tuple[pd.DataFrame, list[str]]:
    """Every readable results file as one table with a ``_file`` column (index in ``files``)."""
    import pyarrow.dataset as pads
    import pyarrow.parquet as pq

    problems: list[str] = []
    good: list[tuple[int, int]] = []  # (file index, rows)
    for i, p in enumerate(files):
        try:
            meta = pq.read_metadata(p)
            names = meta.schema.to_arrow_schema().names
        except Exception as e:  # pyarrow raises several types for a damaged file
            problems.append(f"{_rel(p)}: skipped, not a readable Parquet file ({_one_line(e)})")
            continue
        missing = [c for c in REQUIRED_COLUMNS if c not in names]
        if missing:
            problems.append(f"{_rel(p)}: skipped, not a run of mocap_gym.bench (no {missing})")
            continue
        good.append((i, meta.num_rows))
    if not good:
        return pd.DataFrame(), problems
    try:  # one dataset scan: far faster than a read per file for the paper grid's 12,960 runs
        table = pads.dataset([str(files[i]) for i, _ in good], format="parquet").to_table()
        if table.num_rows != sum(n for _, n in good):
            raise ValueError("row count differs from the files' metadata")
        df = table.to_pandas()
        df["_file"] = np.repeat([i for i, _ in good], [n for _, n in good])
        return df, problems
    except Exception:  # a damaged page or a column of another type: read file by file
        pass
    parts = []
    for i, _ in good:
        try:
            part = pq.read_table(files[i]).to_pandas()
        except Exception as e:
            problems.append(
                f"{_rel(files[i])}: skipped, not a readable Parquet file ({_one_line(e)})"
            )
            continue
        parts.append(part.assign(_file=i))
    return (pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()), problems


def _one_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return f"{type(e).__name__}: {text[0] if text else ''}"


def _valid_files(
    df: pd.DataFrame, files: list[Path], across_rows: bool
) -> tuple[pd.DataFrame, list[str]]:
    """Drop the files whose rows break the results schema (one check of the whole table
    first: file by file only when it finds something)."""
    if df.empty or not results_problems(df.drop(columns="_file"), across_rows=across_rows):
        return df, []
    problems, keep = [], []
    for i, part in df.groupby("_file", sort=True):
        why = results_problems(part.drop(columns="_file"), across_rows=across_rows)
        if why:
            problems.append(f"{_rel(files[i])}: skipped, {why[0]}")
        else:
            keep.append(part)
    return (pd.concat(keep, ignore_index=True) if keep else df.iloc[:0]), problems


def _one_run_per_file(df: pd.DataFrame, files: list[Path]) -> tuple[pd.DataFrame, list[str]]:
    """Drop the files that hold other than one run id."""
    n_ids = df.groupby("_file", sort=True)["run_id"].nunique()
    several = n_ids.index[n_ids != 1]
    problems = [
        f"{_rel(files[i])}: skipped, a run file holds one run, this one holds {n_ids[i]} run ids"
        for i in several
    ]
    return df[~df["_file"].isin(several)], problems


def _one_copy_per_run(df: pd.DataFrame, files: list[Path]) -> tuple[pd.DataFrame, list[str]]:
    """Keep one file per run: per run id, then per run coordinates. The file named after its
    run id is kept first, then the first by name; see :func:`scan_results`."""
    if df.empty:
        return df, []
    keys = [*RUN_KEYS, *((PROTOCOL,) if PROTOCOL in df.columns else ())]
    first = df.drop_duplicates("_file")
    first = first.assign(
        _key=first[keys].astype(str).agg("\x1f".join, axis=1),
        _named=[
            files[i].stem == str(r) for i, r in zip(first["_file"], first["run_id"], strict=True)
        ],
        _name=[files[i].name for i in first["_file"]],
    ).sort_values(["_named", "_name"], ascending=[False, True])
    problems, dropped = [], set()
    by_id: dict[str, int] = {}
    by_key: dict[str, int] = {}
    for i, rid, key in zip(first["_file"], first["run_id"].astype(str), first["_key"], strict=True):
        if rid in by_id:
            j = by_id[rid]
            a = df[df["_file"] == i].drop(columns="_file").reset_index(drop=True)
            b = df[df["_file"] == j].drop(columns="_file").reset_index(drop=True)
            same = "same content" if a.equals(b) else "its content differs"
            problems.append(
                f"{_rel(files[i])}: skipped, a duplicate of {_rel(files[j])} (run id {rid}, "
                f"{same}); a run is counted once"
            )
            dropped.add(i)
        elif key in by_key:
            problems.append(
                f"{_rel(files[i])}: skipped, the same run as {_rel(files[by_key[key]])} under "
                "another run id (a run of another grid context?); a run is counted once"
            )
            dropped.add(i)
        else:
            by_id[rid], by_key[key] = i, i
    problems.sort()
    return df[~df["_file"].isin(dropped)], problems


def finished_runs(out: str | os.PathLike[str]) -> dict[str, str]:
    """run_id → status ("ok" / "failed") of every usable run stored in ``out`` (the run id
    inside each file; see :func:`scan_results` for the files left out)."""
    return _statuses(scan_results(out).table)


def _statuses(table: pd.DataFrame) -> dict[str, str]:
    if table.empty:
        return {}
    failed = table.groupby("run_id", sort=False)["status"].agg(lambda s: (s == "failed").any())
    return {str(k): "failed" if v else "ok" for k, v in failed.items()}


def load_results(out: str | os.PathLike[str]) -> pd.DataFrame:
    """Every usable run of ``out`` as one table, sorted by run coordinates and frame.

    Files left out (see :func:`scan_results`) are logged as warnings; use
    :func:`scan_results` to get the list.

    Raises:
        ValueError: ``out`` holds no readable ``grid.json``.
    """
    out = Path(out)
    if read_grid_json(out) is None:
        raise ValueError(f"{str(out)!r} holds no {GRID_JSON}: not a results folder")
    stored = scan_results(out)
    for line in stored.problems:
        log.warning("%s", line)
    return stored.table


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
        _write_grid_json(out, grid, code)
        stored = scan_results(out)
        for line in stored.problems:
            log.warning("%s", line)
        done = _statuses(stored.table)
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
        summary = RunSummary(
            out, len(runs), skipped, completed, failed, time.perf_counter() - t_start, ex.describe()
        )
        log.info(summary.message(), extra=_PER_RUN)  # the console gets it from the caller
        return summary


def grid_from_dir(out: str | os.PathLike[str]) -> Grid:
    """The grid stored in ``out/grid.json`` (for ``run --resume --out DIR``)."""
    meta = check_results_dir(out, None, resume=True)
    if meta is None:  # pragma: no cover - check_results_dir raised already
        raise ValueError(f"{out} holds no {GRID_JSON}")
    return Grid.from_dict(meta["grid"], source=f"{out}/{GRID_JSON}")
