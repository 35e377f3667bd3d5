"""The results folder of a grid: its ``grid.json``, its run files, and reading them back.

Layout of a results folder ``DIR``::

    DIR/grid.json             format version, context, the grid (JSON)
    DIR/bench.log             what happened, run by run (appended to by every invocation)
    DIR/runs/<run_id>.parquet one file per finished run (ok or failed), written atomically

The rows of a run file follow :data:`COLUMNS` (see :mod:`mocap_gym.bench.runner`, which writes
them, and :mod:`mocap_gym.bench.schema`, which validates them). :func:`scan_results` reads a
folder back run by run, identifying each run by the ``run_id`` inside its file, and leaves out
(with one line each) the files that are damaged, foreign, impossible or duplicates.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mocap_gym.bench.grid import Grid
from mocap_gym.bench.run_spec import FORMAT_VERSION
from mocap_gym.bench.schema import PROTOCOL, REQUIRED_COLUMNS, RUN_KEYS, results_problems

log = logging.getLogger("mocap_gym.bench")

__all__ = [
    "COLUMNS",
    "GRID_JSON",
    "StoredResults",
    "check_results_dir",
    "code_version",
    "finished_runs",
    "load_results",
    "read_grid_json",
    "scan_results",
    "statuses",
    "write_grid_json",
    "write_run",
]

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
FORMAT_NAME = "mocap_gym.bench results"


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
    if meta.get("format") == FORMAT_NAME and meta.get("version") == FORMAT_VERSION:
        _check_grid_json(path, meta)
    return meta


def _check_grid_json(path: Path, meta: dict[str, Any]) -> None:
    """Refuse a grid.json of this format whose fields are not what :func:`write_grid_json`
    writes: ``grid`` must load as a :class:`Grid` and ``context`` must be that grid's."""
    for key in ("context", "grid"):
        if not isinstance(meta.get(key), dict):
            raise ValueError(
                f"{path} is malformed: {key!r} must be a JSON object, got "
                f"{type(meta.get(key)).__name__}"
            )
    for key, kind in (("mocap_gym", str), ("updated", str), ("code", dict)):
        if key in meta and not isinstance(meta[key], kind):
            raise ValueError(
                f"{path} is malformed: {key!r} must be a JSON {kind.__name__}, got {meta[key]!r}"
            )
    try:
        grid = Grid.from_dict(meta["grid"], source=f"{path}: 'grid'")
    except ValueError as e:
        raise ValueError(f"{path} is malformed: {e}") from None
    if json.dumps(meta["context"], sort_keys=True) != json.dumps(grid.context(), sort_keys=True):
        # (as JSON text: False == 0 in Python, not in the file)
        raise ValueError(
            f"{path} is malformed: 'context' {meta['context']!r} is not its grid's "
            f"{grid.context()!r}"
        )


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
    if meta.get("format") != FORMAT_NAME or meta.get("version") != FORMAT_VERSION:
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


def write_grid_json(out: Path, grid: Grid, code: dict[str, Any]) -> None:
    import mocap_gym

    meta = {
        "format": FORMAT_NAME,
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
    return statuses(scan_results(out).table)


def statuses(table: pd.DataFrame) -> dict[str, str]:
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
