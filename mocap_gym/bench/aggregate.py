"""Per-run and per-cell aggregation of a results table (schema: :mod:`mocap_gym.bench.schema`).

**Units of analysis.** A *run* is one (algorithm, options, layout, budget, sequence, seed);
its error is the mean of ``error_mm`` over its frames with valid ground truth (the paper's
Eq. 20 sequence error). A *problem* (the blocking unit of the Friedman test and the unit of
pairing of the Wilcoxon test) is one (layout, budget, sequence, seed): the algorithms are
ranked on the run errors they obtain on the same problem. When a pair compares layouts
instead of algorithms, the problem is (algorithm, budget, sequence, seed). Errors are
lower-is-better throughout.

An algorithm that appears with more than one ``options`` string is split into treatments
labelled ``name[options]`` (see :func:`treatment_labels`); otherwise the treatment label is
the bare algorithm name.
"""

from __future__ import annotations

from collections.abc import Iterable

import pandas as pd

from mocap_gym.bench.schema import DEFAULT_PROTOCOL, PROBLEM_KEYS, PROTOCOL, RUN_KEYS, ok_frames

__all__ = [
    "order_algorithms",
    "problem_table",
    "run_summary",
    "summary_table",
    "treatment_labels",
]

#: The paper's order of its eight algorithms (tables and figures list them so).
_CANONICAL_ORDER = ("apf", "psapf", "cmaes", "h-cmaes", "de", "h-de", "pso", "h-pso")


def treatment_labels(df: pd.DataFrame) -> pd.Series:
    """Treatment label per row: the algorithm name, or ``name[options]`` when that algorithm
    appears with several ``options`` strings (so distinct settings are never pooled); followed
    by ``@protocol`` when the results hold several protocols (``cmaes@fair``)."""
    n_opts = df.groupby("algorithm")["options"].transform("nunique")
    plain = df["algorithm"].astype(str)
    labels = plain.where(n_opts <= 1, plain + "[" + df["options"].astype(str) + "]")
    if PROTOCOL in df.columns:
        protocol = df[PROTOCOL].fillna(DEFAULT_PROTOCOL).astype(str)
        if protocol.nunique() > 1:
            labels = labels + "@" + protocol
    return labels


def order_algorithms(names: Iterable[str]) -> list[str]:
    """Sort treatment names: the paper's order (apf, psapf, cmaes, h-cmaes, de, h-de, pso,
    h-pso) first, then any other name alphabetically; ``name[options]`` and ``name@protocol``
    follow ``name``."""

    def key(name: str) -> tuple[int, str]:
        base = name.split("[", 1)[0].split("@", 1)[0]
        rank = _CANONICAL_ORDER.index(base) if base in _CANONICAL_ORDER else len(_CANONICAL_ORDER)
        return rank, name

    return sorted(set(names), key=key)


def run_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Mean error per successful run.

    Returns one row per run with the :data:`RUN_KEYS`, ``treatment`` (see
    :func:`treatment_labels`), ``run_id``, ``error_mm`` (mean over frames with valid ground
    truth, mm; NaN if none), ``median_error_mm``, ``n_frames``, ``n_valid_frames``,
    ``evaluations`` (mean per frame) and ``wall_s`` (mean per frame, s).
    """
    frames = ok_frames(df)
    cols = [
        *RUN_KEYS,
        "treatment",
        "run_id",
        "error_mm",
        "median_error_mm",
        "n_frames",
        "n_valid_frames",
        "evaluations",
        "wall_s",
    ]
    if frames.empty:
        return pd.DataFrame(columns=cols)
    frames["treatment"] = treatment_labels(frames)
    g = frames.groupby([*RUN_KEYS, "treatment", "run_id"], sort=True)
    out = g.agg(
        error_mm=("error_mm", "mean"),
        median_error_mm=("error_mm", "median"),
        n_frames=("frame", "size"),
        n_valid_frames=("error_mm", "count"),
        evaluations=("evaluations", "mean"),
        wall_s=("wall_s", "mean"),
    ).reset_index()
    return out[cols]


def summary_table(df: pd.DataFrame) -> pd.DataFrame:
    """Mean and median error per treatment × layout × budget × sequence.

    Statistics are over all valid frames of all seeds (the distribution of the paper's
    Fig. 7 boxes). Columns: ``treatment, layout, budget, sequence, n_runs, n_frames,
    mean_error_mm, median_error_mm, std_error_mm, mean_run_error_mm, wall_s_per_frame``.
    """
    frames = ok_frames(df)
    cols = [
        "treatment",
        "layout",
        "budget",
        "sequence",
        "n_runs",
        "n_frames",
        "mean_error_mm",
        "median_error_mm",
        "std_error_mm",
        "mean_run_error_mm",
        "wall_s_per_frame",
    ]
    if frames.empty:
        return pd.DataFrame(columns=cols)
    frames["treatment"] = treatment_labels(frames)
    keys = ["treatment", "layout", "budget", "sequence"]
    g = frames.groupby(keys)
    out = g.agg(
        n_runs=("run_id", "nunique"),
        n_frames=("error_mm", "count"),
        mean_error_mm=("error_mm", "mean"),
        median_error_mm=("error_mm", "median"),
        std_error_mm=("error_mm", "std"),
        wall_s_per_frame=("wall_s", "mean"),
    ).reset_index()
    runs = run_summary(df).groupby(keys)["error_mm"].mean().rename("mean_run_error_mm")
    out = out.merge(runs.reset_index(), on=keys, how="left")
    order = {name: i for i, name in enumerate(order_algorithms(out["treatment"]))}
    out = out.sort_values(
        ["layout", "budget", "sequence", "treatment"],
        key=lambda s: s.map(order) if s.name == "treatment" else s,
    )
    return out[cols].reset_index(drop=True)


def problem_table(
    runs: pd.DataFrame,
    *,
    factor: str = "treatment",
    value: str = "error_mm",
    complete: bool = True,
) -> tuple[pd.DataFrame, int]:
    """Pivot per-run errors into a problems × treatments table.

    Args:
        runs: output of :func:`run_summary` (possibly filtered, e.g. to one layout).
        factor: column whose levels become the table's columns ("treatment" or "layout").
        value: the per-run value to tabulate.
        complete: drop problems (rows) that lack a value for some column, as the Friedman
            test needs complete blocks.

    Returns:
        ``(table, n_dropped)``: rows indexed by the remaining run coordinates (the problem),
        columns ordered by :func:`order_algorithms`; ``n_dropped`` counts incomplete rows.
    """
    if factor not in ("treatment", "layout"):
        raise ValueError(f"factor must be 'treatment' or 'layout', got {factor!r}")
    keys = (
        list(PROBLEM_KEYS) if factor == "treatment" else ["treatment", "budget", "sequence", "seed"]
    )
    if runs.empty:
        return pd.DataFrame(), 0
    dup = runs.duplicated([*keys, factor])
    if dup.any():
        raise ValueError(
            f"{int(dup.sum())} runs share the same ({', '.join([*keys, factor])}); "
            "deduplicate the results (one run per coordinate) before ranking"
        )
    table = runs.pivot(index=keys, columns=factor, values=value)
    table = table[order_algorithms(table.columns)] if factor == "treatment" else table
    table.columns.name = factor
    n_dropped = 0
    if complete:
        keep = table.notna().all(axis=1)
        n_dropped = int((~keep).sum())
        table = table[keep]
    return table, n_dropped
