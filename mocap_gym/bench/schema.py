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
    "PROBLEM_KEYS",
    "REQUIRED_COLUMNS",
    "RUN_KEYS",
    "failed_runs",
    "ok_frames",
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


def validate_results(df: pd.DataFrame) -> pd.DataFrame:
    """Check the results schema and return a normalised copy.

    ``layout``, ``algorithm``, ``options``, ``sequence``, ``run_id`` and ``status`` become
    ``str``; ``budget``, ``seed`` and ``frame`` become ``int``; ``error_mm``, ``fitness`` and
    ``wall_s`` become ``float``. A missing ``traceback`` column is added (empty strings).

    Raises:
        ValueError: a required column is missing, or ``status`` holds values other than
            "ok" / "failed".
    """
    if not isinstance(df, pd.DataFrame):
        raise ValueError(f"expected a pandas DataFrame of results, got {type(df).__name__}")
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(
            f"results are missing columns {missing}; expected at least {list(REQUIRED_COLUMNS)} "
            "(one row per (run, frame), as written by `python -m mocap_gym.bench run`)"
        )
    out = df.copy()
    for col in ("algorithm", "options", "layout", "sequence", "run_id", "status"):
        out[col] = out[col].astype(str)
    for col in ("budget", "seed", "frame"):
        out[col] = out[col].astype(np.int64)
    for col in ("error_mm", "fitness", "wall_s", "evaluations"):
        out[col] = out[col].astype(np.float64)
    if "traceback" not in out.columns:
        out["traceback"] = ""
    out["traceback"] = out["traceback"].fillna("").astype(str)
    bad = sorted(set(out["status"]) - {"ok", "failed"})
    if bad:
        raise ValueError(f"column 'status' must be 'ok' or 'failed', found {bad}")
    return out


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
