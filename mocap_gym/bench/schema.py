"""The results schema of the benchmark: column names, dtypes, validation of a results table.

``python -m mocap_gym.bench run`` writes one row per (run, frame) with the columns

============  =========  =====================================================================
column        dtype      meaning
============  =========  =====================================================================
algorithm     str        optimizer registry name ("apf", "h-cmaes", ... or any name)
options       str        the optimizer options as JSON
layout        str        DOF layout, "28", "39" or "51"
budget        int        fitness evaluations per frame
sequence      str        e.g. "S1_walking"
seed          int        run seed
frame         int        frame index; -1 on the single row of a failed run
error_mm      float      tracking error of the frame in mm (NaN: no valid ground truth)
fitness       float      best fitness of the frame (lower is better)
evaluations   int        evaluations spent on the frame
wall_s        float      wall time of the frame, seconds
run_id        str        identifier of the run
status        str        "ok" or "failed"
traceback     str        failed runs only (the column may be absent when nothing failed)
============  =========  =====================================================================

Every function of the statistics (:mod:`mocap_gym.bench.aggregate`,
:mod:`mocap_gym.bench.findings`) takes such a table and validates it with
:func:`validate_results` first.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = [
    "DEFAULT_PROTOCOL",
    "PROBLEM_KEYS",
    "PROTOCOL",
    "REQUIRED_COLUMNS",
    "RUN_KEYS",
    "by_protocol",
    "failed_runs",
    "ok_frames",
    "protocols",
    "results_problems",
    "validate_results",
]

#: Columns every results frame must have (``traceback`` is optional).
REQUIRED_COLUMNS: tuple[str, ...] = (
    "algorithm",
    "options",
    "layout",
    "budget",
    "sequence",
    "seed",
    "frame",
    "error_mm",
    "fitness",
    "evaluations",
    "wall_s",
    "run_id",
    "status",
)
#: Coordinates that identify one run.
RUN_KEYS: tuple[str, ...] = ("algorithm", "options", "layout", "budget", "sequence", "seed")
#: Coordinates of one problem: the Friedman block and the Wilcoxon unit of pairing.
PROBLEM_KEYS: tuple[str, ...] = ("layout", "budget", "sequence", "seed")


#: Columns of text; of integers; of real numbers (``evaluations`` is stored as float).
_TEXT = ("algorithm", "options", "layout", "sequence", "run_id", "status")
_INTEGER = ("budget", "seed", "frame")
_REAL = ("error_mm", "fitness", "wall_s", "evaluations")
#: Optional text column: the tracking protocol of the run.
PROTOCOL = "protocol"
#: The protocol of results without a ``protocol`` column (they were all run under it).
DEFAULT_PROTOCOL = "paper"


def validate_results(df: pd.DataFrame) -> pd.DataFrame:
    """Check the results schema and the values, and return a normalised copy.

    ``layout``, ``algorithm``, ``options``, ``sequence``, ``run_id`` and ``status`` become
    ``str``; ``budget``, ``seed`` and ``frame`` become ``int``; ``error_mm``, ``fitness``,
    ``wall_s`` and ``evaluations`` become ``float``. A missing ``traceback`` column is added
    (empty strings); a ``protocol`` column, when present, becomes ``str`` (its missing values,
    rows of older results, become :data:`DEFAULT_PROTOCOL`).

    Raises:
        ValueError: a required column is missing, or the values break the schema (see
            :func:`results_problems`); the message names the column, what was expected and
            what came.
    """
    out, problems = _normalise(df)
    if problems:
        more = f" (and {len(problems) - 3} more)" if len(problems) > 3 else ""
        raise ValueError("invalid results: " + "; ".join(problems[:3]) + more)
    return out


def results_problems(df: pd.DataFrame, *, across_rows: bool = True) -> list[str]:
    """Every way ``df`` breaks the results schema, one sentence each (empty: valid).

    Besides the columns and their types: ``status`` is "ok" or "failed"; ``budget`` >= 1,
    ``seed`` >= 0, ``frame`` >= 0 on ok rows (-1 on a failed run's row); ``error_mm`` is NaN
    (no valid ground truth) or finite and >= 0; ``fitness`` and ``wall_s`` are finite on ok
    rows (``wall_s`` >= 0); ``evaluations`` is a whole number >= 0; no (run_id, frame) pair
    repeats (a run counted twice); each run_id names one run (one set of run coordinates) and
    each run is named by one run_id. ``across_rows=False`` checks each row alone (columns,
    types, values), not the last three rules.

    Raises:
        ValueError: ``df`` is not a DataFrame or lacks a required column.
    """
    return _normalise(df, across_rows)[1]


def _example(df: pd.DataFrame, bad: pd.Series | np.ndarray) -> str:
    """``N row(s), e.g. run <run_id>`` for the rows ``bad``."""
    bad = np.asarray(bad, dtype=bool)
    first = df["run_id"].to_numpy()[np.argmax(bad)]
    return f"{int(bad.sum())} row(s), e.g. run {first}"


def _normalise(df: pd.DataFrame, across_rows: bool = True) -> tuple[pd.DataFrame, list[str]]:
    """The normalised copy of ``df`` and the list of its problems (see results_problems)."""
    if not isinstance(df, pd.DataFrame):
        raise ValueError(f"expected a pandas DataFrame of results, got {type(df).__name__}")
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(
            f"results are missing columns {missing}; expected at least {list(REQUIRED_COLUMNS)} "
            "(one row per (run, frame), as written by `python -m mocap_gym.bench run`)"
        )
    out = df.copy()
    problems: list[str] = []
    if PROTOCOL in out.columns:  # rows of older results, mixed in, hold no protocol
        out[PROTOCOL] = out[PROTOCOL].fillna(DEFAULT_PROTOCOL)
    for col in (*_TEXT, *((PROTOCOL,) if PROTOCOL in out.columns else ())):
        if out[col].isna().any():
            missing = _example(out, out[col].isna())
            problems.append(f"column {col!r} must hold text, found {missing} missing")
        out[col] = out[col].astype(str)
    for col, kind in [(c, "int") for c in _INTEGER] + [(c, "float") for c in _REAL]:
        values, problem = _to_number(out[col], col, kind, out)
        if problem:
            problems.append(problem)
        out[col] = values
    if "traceback" not in out.columns:
        out["traceback"] = ""
    out["traceback"] = out["traceback"].fillna("").astype(str)
    if problems:  # values of the wrong type: the checks below would only repeat them
        return out, problems
    bad = sorted(set(out["status"]) - {"ok", "failed"})
    if bad:
        problems.append(f"column 'status' must be 'ok' or 'failed', found {bad}")
    problems += _value_problems(out)
    if across_rows:
        problems += _repeat_problems(out)
    return out, problems


def _to_number(s: pd.Series, col: str, kind: str, df: pd.DataFrame) -> tuple[pd.Series, str | None]:
    """``s`` as int64 (``kind="int"``) or float64, and the problem if it is not such a column."""
    dtype = np.int64 if kind == "int" else np.float64
    what = "integers" if kind == "int" else "real numbers"
    if pd.api.types.is_bool_dtype(s) or pd.api.types.is_complex_dtype(s):
        return s, f"column {col!r} must hold {what}, got dtype {s.dtype}"
    try:
        num = pd.to_numeric(s, errors="raise").astype(np.float64)
    except (TypeError, ValueError) as e:
        return s, f"column {col!r} must hold {what}, got values such as {_first_bad(s)!r} ({e})"
    if kind == "float":
        return num, None
    arr = num.to_numpy()
    bad = ~np.isfinite(arr) | (np.round(arr) != arr)
    if bad.any():
        return (
            s,
            f"column {col!r} must hold integers, found {_example(df, bad)} such as {arr[bad][0]!r}",
        )
    return num.astype(dtype), None


def _first_bad(s: pd.Series) -> object:
    """The first value of ``s`` that is not a number."""
    for v in s:
        try:
            float(v)
        except (TypeError, ValueError):
            return v
    return s.iloc[0]


def _value_problems(out: pd.DataFrame) -> list[str]:
    """Impossible values of a normalised table, one sentence per rule broken."""
    problems = []
    ok = (out["status"] == "ok").to_numpy()
    err = out["error_mm"].to_numpy()
    rules = [
        (out["budget"].to_numpy() < 1, "column 'budget' must be >= 1"),
        (out["seed"].to_numpy() < 0, "column 'seed' must be >= 0"),
        (out["frame"].to_numpy() < -1, "column 'frame' must be >= 0 (-1 on a failed run's row)"),
        (ok & (out["frame"].to_numpy() < 0), "column 'frame' must be >= 0 on ok rows"),
        (np.isinf(err), "column 'error_mm' must be finite or NaN (no ground truth), found inf"),
        (err < 0, "column 'error_mm' must be >= 0 (a distance in mm), found negative values"),
        (
            ok & ~np.isfinite(out["fitness"].to_numpy()),
            "column 'fitness' must be finite on ok rows",
        ),
        (ok & ~np.isfinite(out["wall_s"].to_numpy()), "column 'wall_s' must be finite on ok rows"),
        (out["wall_s"].to_numpy() < 0, "column 'wall_s' must be >= 0 (seconds)"),
    ]
    ev = out["evaluations"].to_numpy()
    rules.append(
        (
            ~np.isfinite(ev) | (ev < 0) | (np.round(ev) != ev),
            "column 'evaluations' must be a whole number >= 0",
        )
    )
    for bad, rule in rules:
        if bad.any():
            problems.append(f"{rule}: {_example(out, bad)}")
    return problems


def _repeat_problems(out: pd.DataFrame) -> list[str]:
    """Rows or runs that repeat (a run counted twice), one sentence per kind."""
    problems = []
    dup = out.duplicated(["run_id", "frame"]).to_numpy()
    if dup.any():
        problems.append(
            f"(run_id, frame) pairs repeat: {_example(out, dup)}: a run counted twice? "
            "Keep one copy of each run"
        )
    keys = [*RUN_KEYS, *((PROTOCOL,) if PROTOCOL in out.columns else ())]
    runs = out.drop_duplicates(["run_id", *keys])
    for dup, what in [
        (runs.duplicated("run_id"), "one run_id names runs of different coordinates"),
        (runs.duplicated(keys), "one run (the same coordinates) is stored under several run_ids"),
    ]:
        if dup.any():
            problems.append(f"{what}: {_example(runs, dup)}: a run counted twice?")
    return problems


def protocols(df: pd.DataFrame) -> list[str]:
    """The tracking protocols of the results, sorted: the ``protocol`` column's values, or
    ``[DEFAULT_PROTOCOL]`` for results without one (empty results: none)."""
    if df.empty:
        return []
    if PROTOCOL not in df.columns:
        return [DEFAULT_PROTOCOL]
    return sorted(set(df[PROTOCOL].fillna(DEFAULT_PROTOCOL).astype(str)))


def by_protocol(df: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """The results split by tracking protocol, ``[(name, rows), ...]`` sorted by name, in the
    order of :func:`protocols`; rows without a protocol (no column, or NaN) are
    :data:`DEFAULT_PROTOCOL`'s, and each part's ``protocol`` column holds its name."""
    if df.empty:
        return []
    if PROTOCOL in df.columns:
        col = df[PROTOCOL].fillna(DEFAULT_PROTOCOL).astype(str)
    else:
        col = pd.Series(DEFAULT_PROTOCOL, index=df.index)
    return [
        (str(name), part.assign(**{PROTOCOL: str(name)}))
        for name, part in df.groupby(col, sort=True)
    ]


def ok_frames(df: pd.DataFrame) -> pd.DataFrame:
    """Frame rows of successful runs (``status == "ok"`` and ``frame >= 0``), validated."""
    df = validate_results(df)
    return df[(df["status"] == "ok") & (df["frame"] >= 0)].reset_index(drop=True)


def failed_runs(df: pd.DataFrame) -> pd.DataFrame:
    """One row per failed run: its coordinates, ``run_id`` and ``error``.

    ``error`` is the exception line of the traceback: its last non-empty line when the text
    is a Python traceback ("Traceback (most recent call last): ..."), else its first line.
    """
    df = validate_results(df)
    failed = df[df["status"] == "failed"].drop_duplicates("run_id")
    cols = ["run_id", *RUN_KEYS, "error"]
    if failed.empty:
        return pd.DataFrame(columns=cols)

    def _headline(tb: str) -> str:
        lines = [ln.strip() for ln in tb.splitlines() if ln.strip()]
        if not lines:
            return "(no traceback recorded)"
        return lines[-1] if lines[0].startswith("Traceback") else lines[0]

    failed = failed.assign(error=failed["traceback"].map(_headline))
    return failed[cols].sort_values("run_id").reset_index(drop=True)
