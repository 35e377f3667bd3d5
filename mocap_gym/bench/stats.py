"""Non-parametric statistics over benchmark results (SPEC §7, issue 5 item 4).

The analysis follows the paper's section 5.4 and the protocol it cites (Demšar 2006;
García et al. 2009): a Friedman test with the Iman–Davenport correction over a table of
problems × algorithms, Holm's step-down post-hoc against a control (the best average rank),
and Wilcoxon signed-rank tests for the pairs the paper asks about (each evolutionary
algorithm against its particle-filter counterpart, hierarchical against holistic, 39 against
28 DOF).

Everything here is a pure function of a pandas DataFrame of results in the schema written by
``python -m mocap_gym.bench run``: one row per (run, frame) with the columns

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

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pandas as pd
from scipy import stats as sps

__all__ = [
    "FINDINGS",
    "HIERARCHICAL_COUNTERPART",
    "PF_COUNTERPART",
    "PROBLEM_KEYS",
    "REQUIRED_COLUMNS",
    "RUN_KEYS",
    "SYNTHETIC_MEANS",
    "FriedmanResult",
    "HolmResult",
    "Pair",
    "evaluate_findings",
    "failed_runs",
    "friedman_iman_davenport",
    "holm_adjust",
    "holm_vs_control",
    "ok_frames",
    "order_algorithms",
    "paper_pairs",
    "problem_table",
    "run_summary",
    "summary_table",
    "synthetic_results",
    "treatment_labels",
    "validate_results",
    "wilcoxon_pairs",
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

#: Each evolutionary algorithm's particle-filter counterpart (paper finding i).
PF_COUNTERPART: Mapping[str, str] = {
    "cmaes": "apf",
    "de": "apf",
    "pso": "apf",
    "h-cmaes": "psapf",
    "h-de": "psapf",
    "h-pso": "psapf",
}
#: Each hierarchical evolutionary algorithm's holistic version (paper finding iii).
HIERARCHICAL_COUNTERPART: Mapping[str, str] = {"h-cmaes": "cmaes", "h-de": "de", "h-pso": "pso"}
_EVOLUTIONARY = frozenset(PF_COUNTERPART)
_CANONICAL_ORDER = ("apf", "psapf", "cmaes", "h-cmaes", "de", "h-de", "pso", "h-pso")

#: The paper's three findings, in the order of its abstract.
FINDINGS: Mapping[str, str] = {
    "ea_beats_pf": "every evolutionary algorithm beats its particle-filter counterpart",
    "dof39_beats_dof28": "the 39-DOF model beats the 28-DOF one (evolutionary algorithms)",
    "hierarchical_beats_holistic": "hierarchical beats holistic for every evolutionary algorithm",
}


# --------------------------------------------------------------------------------------------
# Validation and per-run aggregation
# --------------------------------------------------------------------------------------------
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


def treatment_labels(df: pd.DataFrame) -> pd.Series:
    """Treatment label per row: the algorithm name, or ``name[options]`` when that algorithm
    appears with several ``options`` strings (so distinct settings are never pooled)."""
    n_opts = df.groupby("algorithm")["options"].transform("nunique")
    plain = df["algorithm"].astype(str)
    return plain.where(n_opts <= 1, plain + "[" + df["options"].astype(str) + "]")


def order_algorithms(names: Iterable[str]) -> list[str]:
    """Sort treatment names: the paper's order (apf, psapf, cmaes, h-cmaes, de, h-de, pso,
    h-pso) first, then any other name alphabetically; ``name[options]`` follows ``name``."""

    def key(name: str) -> tuple[int, str]:
        base = name.split("[", 1)[0]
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


# --------------------------------------------------------------------------------------------
# Friedman / Iman–Davenport and Holm
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FriedmanResult:
    """Friedman test with the Iman–Davenport correction.

    Attributes:
        algorithms: column names of the table, in order.
        n: number of problems (blocks); k: number of algorithms.
        average_ranks: mean rank per algorithm (1 = best, ties get the average rank).
        chi2, chi2_p: Friedman statistic (tie-corrected, as ``scipy.stats.friedmanchisquare``)
            and its χ²(k−1) p-value.
        f_statistic, df1, df2, f_p: Iman–Davenport F = (n−1)χ² / (n(k−1) − χ²) with
            (k−1, (k−1)(n−1)) degrees of freedom and its p-value. ``inf`` (p = 0) when every
            problem ranks the algorithms identically without ties.
        all_tied: every problem tied all algorithms: no evidence of a difference (χ² = F = 0,
            p = 1 by convention).
    """

    algorithms: tuple[str, ...]
    n: int
    k: int
    average_ranks: pd.Series
    chi2: float
    chi2_p: float
    f_statistic: float
    df1: int
    df2: int
    f_p: float
    all_tied: bool = False

    @property
    def best(self) -> str:
        """The algorithm with the lowest average rank (first in table order on a tie)."""
        return str(self.average_ranks.idxmin())


def _as_table(table: pd.DataFrame | np.ndarray) -> pd.DataFrame:
    if isinstance(table, pd.DataFrame):
        out = table.astype(np.float64)
    else:
        arr = np.asarray(table, dtype=np.float64)
        if arr.ndim != 2:
            raise ValueError(f"expected a 2-D (n_problems, k_algorithms) table, got {arr.shape}")
        out = pd.DataFrame(arr, columns=[str(i) for i in range(arr.shape[1])])
    n, k = out.shape
    if k < 2:
        raise ValueError(f"need at least 2 algorithms (columns) to compare, got {k}")
    if n < 2:
        raise ValueError(f"need at least 2 problems (rows) to rank algorithms across, got {n}")
    nan = int(out.isna().to_numpy().sum())
    if nan:
        raise ValueError(
            f"the table has {nan} NaN cells; the Friedman test needs complete blocks "
            "(use problem_table(..., complete=True) to drop incomplete problems)"
        )
    return out


def friedman_iman_davenport(table: pd.DataFrame | np.ndarray) -> FriedmanResult:
    """Friedman test over ``table`` (n_problems × k_algorithms, lower is better) with the
    Iman–Davenport F correction (Demšar 2006, eqs. for χ²_F and F_F).

    Ranks are taken within each row, 1 for the lowest error, ties by average rank; χ² uses
    the usual tie correction so that it equals ``scipy.stats.friedmanchisquare``.

    Raises:
        ValueError: fewer than 2 algorithms or 2 problems, or NaN cells.
    """
    tab = _as_table(table)
    n, k = tab.shape
    ranks = sps.rankdata(tab.to_numpy(), axis=1, method="average")
    avg = pd.Series(ranks.mean(axis=0), index=[str(c) for c in tab.columns], name="average_rank")
    # Tie correction: 1 - sum(t^3 - t) / (n k (k^2 - 1)), t over tie groups within rows.
    ties = 0.0
    for row in ranks:
        _, counts = np.unique(row, return_counts=True)
        ties += float(np.sum(counts.astype(np.float64) ** 3 - counts))
    correction = 1.0 - ties / (n * k * (k * k - 1))
    df1, df2 = k - 1, (k - 1) * (n - 1)
    if correction <= 1e-12:
        return FriedmanResult(tuple(avg.index), n, k, avg, 0.0, 1.0, 0.0, df1, df2, 1.0, True)
    ssum = float(np.sum((ranks.sum(axis=0) - n * (k + 1) / 2.0) ** 2))
    chi2 = 12.0 * ssum / (n * k * (k + 1)) / correction
    chi2_p = float(sps.chi2.sf(chi2, df1))
    denom = n * (k - 1) - chi2
    if denom <= 1e-12 * max(1.0, n * (k - 1)):
        f_stat, f_p = float("inf"), 0.0
    else:
        f_stat = (n - 1) * chi2 / denom
        f_p = float(sps.f.sf(f_stat, df1, df2))
    return FriedmanResult(
        tuple(avg.index), n, k, avg, float(chi2), chi2_p, float(f_stat), df1, df2, f_p
    )


def holm_adjust(pvalues: Sequence[float] | np.ndarray) -> np.ndarray:
    """Holm step-down adjusted p-values, in the input order.

    Sorting p ascending, ``p_adj(i) = max_{j <= i} min(1, (m - j + 1) p(j))`` (1-based).
    Reject hypothesis i at level α iff ``p_adj(i) <= α``; this is Holm's procedure.
    """
    p = np.asarray(pvalues, dtype=np.float64)
    if p.ndim != 1:
        raise ValueError(f"expected a 1-D sequence of p-values, got shape {p.shape}")
    if np.isnan(p).any() or (p < 0).any() or (p > 1).any():
        raise ValueError(f"p-values must lie in [0, 1] without NaN, got {p.tolist()}")
    m = p.size
    order = np.argsort(p, kind="stable")
    stepped = np.minimum(1.0, (m - np.arange(m)) * p[order])
    adj = np.empty(m)
    adj[order] = np.maximum.accumulate(stepped)
    return adj


@dataclass(frozen=True)
class HolmResult:
    """Holm post-hoc of every algorithm against a control (Demšar 2006, §3.2.2).

    Attributes:
        control: the control algorithm; alpha: family-wise level.
        se: standard error sqrt(k(k+1) / (6n)) of a rank difference.
        table: one row per other algorithm, columns ``algorithm, average_rank, z, p,
            p_holm, reject, better`` where z = (R_i − R_0) / se (positive: the control ranks
            better), p is two-sided, p_holm Holm-adjusted, ``better`` the algorithm with the
            lower average rank.
    """

    control: str
    alpha: float
    se: float
    table: pd.DataFrame = field(repr=False)


def holm_vs_control(
    table: pd.DataFrame | np.ndarray, control: str | None = None, alpha: float = 0.05
) -> HolmResult:
    """Compare every algorithm with ``control`` (default: the best average rank) by the
    rank z-test of the Friedman post-hoc, Holm-adjusted.

    Raises:
        ValueError: as :func:`friedman_iman_davenport`, or ``control`` not a column, or
            ``alpha`` outside (0, 1).
    """
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    fr = friedman_iman_davenport(table)
    ranks = fr.average_ranks
    if control is None:
        control = fr.best
    elif str(control) not in ranks.index:
        raise ValueError(f"control {control!r} is not one of the algorithms {list(ranks.index)}")
    control = str(control)
    se = float(np.sqrt(fr.k * (fr.k + 1) / (6.0 * fr.n)))
    others = [a for a in ranks.index if a != control]
    z = np.array([(ranks[a] - ranks[control]) / se for a in others])
    p = 2.0 * sps.norm.sf(np.abs(z))
    p_adj = holm_adjust(p)
    better = [
        control if zi > 0 else (a if zi < 0 else "tie") for a, zi in zip(others, z, strict=True)
    ]
    out = pd.DataFrame(
        {
            "algorithm": others,
            "average_rank": [float(ranks[a]) for a in others],
            "z": z,
            "p": p,
            "p_holm": p_adj,
            "reject": p_adj <= alpha,
            "better": better,
        }
    )
    out = out.sort_values("p", kind="stable").reset_index(drop=True)
    return HolmResult(control=control, alpha=alpha, se=se, table=out)


# --------------------------------------------------------------------------------------------
# Wilcoxon pairs
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Pair:
    """One paired comparison: level ``a`` against level ``b`` of ``factor``.

    Attributes:
        factor: "treatment" (compare two algorithms on the same problem (layout, budget,
            sequence, seed)) or "layout" (compare two layouts for the same algorithm on the
            same (budget, sequence, seed)).
        a, b: the two levels; the hypothesis under test is "a has lower error than b".
        where: fixed coordinates, e.g. ``(("treatment", "pso"),)`` for a layout pair;
            rows not matching are ignored.
        finding: key of :data:`FINDINGS` this pair is evidence for, or None (informational).
    """

    factor: Literal["treatment", "layout"]
    a: str
    b: str
    where: tuple[tuple[str, str], ...] = ()
    finding: str | None = None

    @property
    def name(self) -> str:
        """Readable name, e.g. ``"h-pso vs pso"`` or ``"pso: 39 vs 28 DOF"``."""
        ctx = ", ".join(v for _, v in self.where)
        unit = " DOF" if self.factor == "layout" else ""
        return f"{ctx + ': ' if ctx else ''}{self.a} vs {self.b}{unit}"


def paper_pairs(
    algorithms_present: Iterable[str], layouts_present: Iterable[str] | None = None
) -> list[Pair]:
    """The comparisons the paper asks about, restricted to what is present.

    * finding i: each EA against its particle-filter counterpart (cmaes, de, pso vs apf;
      h-cmaes, h-de, h-pso vs psapf);
    * finding iii: each hierarchical EA against its holistic version (h-x vs x);
    * finding ii: 39 vs 28 DOF for every algorithm present (``layouts_present`` must contain
      both; None means "assume both"). Only the evolutionary algorithms count towards the
      finding; the others are listed with ``finding=None``.
    """
    present = list(dict.fromkeys(str(a) for a in algorithms_present))
    have = set(present)
    pairs: list[Pair] = []
    for ea in order_algorithms(have & set(PF_COUNTERPART)):
        if PF_COUNTERPART[ea] in have:
            pairs.append(Pair("treatment", ea, PF_COUNTERPART[ea], finding="ea_beats_pf"))
    for h in order_algorithms(have & set(HIERARCHICAL_COUNTERPART)):
        if HIERARCHICAL_COUNTERPART[h] in have:
            pairs.append(
                Pair(
                    "treatment",
                    h,
                    HIERARCHICAL_COUNTERPART[h],
                    finding="hierarchical_beats_holistic",
                )
            )
    layouts = {"28", "39"} if layouts_present is None else {str(x) for x in layouts_present}
    if {"28", "39"} <= layouts:
        for alg in order_algorithms(have):
            finding = "dof39_beats_dof28" if alg in _EVOLUTIONARY else None
            pairs.append(Pair("layout", "39", "28", (("treatment", alg),), finding))
    return pairs


def _signed_rank_sums(d: np.ndarray) -> tuple[float, float]:
    """(R+, R−) of differences ``d`` (zeros already removed), average ranks of |d|."""
    r = sps.rankdata(np.abs(d), method="average")
    return float(r[d > 0].sum()), float(r[d < 0].sum())


def wilcoxon_pairs(df: pd.DataFrame, pairs: Iterable[Pair], alpha: float = 0.05) -> pd.DataFrame:
    """Wilcoxon signed-rank test for each pair, on run mean errors matched per problem.

    **Unit of pairing.** Each observation is the difference of two run errors (mean of
    ``error_mm`` over the run's valid frames) on the same problem: same (layout, budget,
    sequence, seed) for a treatment pair; same (treatment, budget, sequence, seed) for a
    layout pair. Problems where either member is missing (failed run, all-NaN run) are
    dropped. Zero differences are discarded (Wilcoxon's method, scipy ``zero_method="wilcox"``).

    Returns:
        One row per pair: ``pair, factor, a, b, where, finding, n`` (matched problems),
        ``n_nonzero, statistic`` (scipy's, min(R+, R−)), ``p_value`` (two-sided),
        ``r_plus`` (rank sum of problems where a is better), ``r_minus`` (b better),
        ``median_diff_mm`` (median of error_a − error_b; negative: a better),
        ``mean_a_mm, mean_b_mm, better`` (a, b or "tie", from R+ vs R−),
        ``significant`` (p_value <= alpha) and ``note`` (why a test was not run).
        A pair with no matched problem gets n = 0, NaN p-value and a note, never an error.
    """
    runs = run_summary(df)
    rows = []
    for pair in pairs:
        row: dict[str, object] = {
            "pair": pair.name,
            "factor": pair.factor,
            "a": pair.a,
            "b": pair.b,
            "where": ", ".join(f"{k}={v}" for k, v in pair.where),
            "finding": pair.finding,
            "n": 0,
            "n_nonzero": 0,
            "statistic": np.nan,
            "p_value": np.nan,
            "r_plus": np.nan,
            "r_minus": np.nan,
            "median_diff_mm": np.nan,
            "mean_a_mm": np.nan,
            "mean_b_mm": np.nan,
            "better": "",
            "significant": False,
            "note": "",
        }
        if pair.a == pair.b:
            raise ValueError(f"pair {pair.name!r} compares a level with itself")
        sel = runs
        for col, val in pair.where:
            if col not in sel.columns:
                raise ValueError(f"pair {pair.name!r}: unknown column {col!r} in where")
            sel = sel[sel[col].astype(str) == str(val)]
        sel = sel[sel[pair.factor].astype(str).isin([pair.a, pair.b])]
        table, _ = problem_table(sel, factor=pair.factor) if not sel.empty else (pd.DataFrame(), 0)
        if table.empty or pair.a not in table.columns or pair.b not in table.columns:
            row["note"] = "no problem where both members have a valid run"
            rows.append(row)
            continue
        ea = table[pair.a].to_numpy()
        eb = table[pair.b].to_numpy()
        d = ea - eb
        nz = d[d != 0]
        row.update(
            n=int(d.size),
            n_nonzero=int(nz.size),
            median_diff_mm=float(np.median(d)),
            mean_a_mm=float(ea.mean()),
            mean_b_mm=float(eb.mean()),
        )
        if nz.size == 0:
            row.update(
                statistic=0.0,
                p_value=1.0,
                r_plus=0.0,
                r_minus=0.0,
                better="tie",
                note="all differences are zero",
            )
            rows.append(row)
            continue
        # d_b_minus_a > 0 where a is better, so R+ counts problems a wins.
        r_plus, r_minus = _signed_rank_sums(-nz)
        res = sps.wilcoxon(nz, zero_method="wilcox", alternative="two-sided")
        better = pair.a if r_plus > r_minus else (pair.b if r_minus > r_plus else "tie")
        p = float(res.pvalue)
        row.update(
            statistic=float(res.statistic),
            p_value=p,
            r_plus=r_plus,
            r_minus=r_minus,
            better=better,
            significant=bool(p <= alpha),
        )
        if nz.size < 6:
            row["note"] = f"only {nz.size} non-zero differences: p cannot reach 0.05"
        rows.append(row)
    return pd.DataFrame(rows)


def evaluate_findings(wilcoxon: pd.DataFrame, alpha: float = 0.05) -> pd.DataFrame:
    """Verdict on each of the paper's three findings from :func:`wilcoxon_pairs` output.

    Within each finding, the p-values of its tested pairs are Holm-adjusted (the finding is a
    family of claims). A pair *supports* the finding when its ``a`` is better with
    ``p_holm <= alpha``, *contradicts* it when ``b`` is better with ``p_holm <= alpha``.

    Verdicts: "holds" (every pair supports), "contradicted" (some pair contradicts),
    "not significant" (neither, no pair significant), "partly" (some support, none
    contradict), "not testable" (no pair could be tested; see ``reason``).

    Returns:
        One row per finding: ``finding, description, n_pairs, n_tested, n_support,
        n_contradict, max_p_holm, verdict, reason, details`` where ``details`` lists
        ``pair (better, p_holm)``.
    """
    rows = []
    for key, desc in FINDINGS.items():
        sub = wilcoxon[wilcoxon["finding"] == key] if not wilcoxon.empty else wilcoxon
        tested = sub[sub["p_value"].notna()] if not sub.empty else sub
        row: dict[str, object] = {
            "finding": key,
            "description": desc,
            "n_pairs": len(sub),
            "n_tested": len(tested),
            "n_support": 0,
            "n_contradict": 0,
            "max_p_holm": np.nan,
            "verdict": "not testable",
            "reason": "",
            "details": "",
        }
        if sub.empty:
            row["reason"] = "none of its pairs has both members in the results"
        elif tested.empty:
            row["reason"] = "; ".join(sorted(set(sub["note"].astype(str))))
        else:
            p_holm = holm_adjust(tested["p_value"].to_numpy())
            sig = p_holm <= alpha
            support = sig & (tested["better"].to_numpy() == tested["a"].to_numpy())
            contra = sig & (tested["better"].to_numpy() == tested["b"].to_numpy())
            row.update(
                n_support=int(support.sum()),
                n_contradict=int(contra.sum()),
                max_p_holm=float(p_holm.max()),
            )
            if contra.any():
                row["verdict"] = "contradicted"
            elif support.all():
                row["verdict"] = "holds"
            elif support.any():
                row["verdict"] = "partly"
            else:
                row["verdict"] = "not significant"
            row["details"] = "; ".join(
                f"{name} ({better or 'tie'}, p_holm={p:.3g})"
                for name, better, p in zip(tested["pair"], tested["better"], p_holm, strict=True)
            )
            reasons = [f"{len(sub) - len(tested)} pair(s) could not be tested"] * (
                len(tested) < len(sub)
            )
            reasons += [
                f"{name}: {note}"
                for name, note in zip(sub["pair"], sub["note"], strict=True)
                if note
            ]
            row["reason"] = "; ".join(reasons)
        rows.append(row)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------
# Synthetic results (tests, examples, smoke runs of the report)
# --------------------------------------------------------------------------------------------
#: Default per-algorithm mean error (mm) of :func:`synthetic_results`: the paper's ordering
#: (EAs beat their PF counterpart, hierarchical beats holistic).
SYNTHETIC_MEANS: Mapping[str, float] = {
    "apf": 120.0,
    "psapf": 105.0,
    "cmaes": 95.0,
    "h-cmaes": 80.0,
    "de": 100.0,
    "h-de": 85.0,
    "pso": 98.0,
    "h-pso": 83.0,
}


def synthetic_results(
    *,
    algorithms: Mapping[str, float] | None = None,
    layouts: Sequence[str] = ("28", "39"),
    budgets: Sequence[int] = (500, 1500),
    sequences: Sequence[str] = ("S1_walking", "S2_boxing"),
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    n_frames: int = 12,
    layout_effect_mm: Mapping[str, float] | None = None,
    budget_effect_mm: float = -8.0,
    noise_mm: float = 3.0,
    n_failed: int = 1,
    nan_every: int = 5,
    rng_seed: int = 0,
) -> pd.DataFrame:
    """A results frame in the benchmark schema with planted effects.

    Frame error (mm) = algorithm mean + layout effect + budget effect · log2(budget / 500)
    + a per-(sequence, seed) difficulty shared by all algorithms (so pairing matters)
    + a slow trend along the frames + Gaussian noise (``noise_mm``). Every ``nan_every``-th
    frame has NaN error (no ground truth); 0 disables. The first ``n_failed`` runs (in grid
    order) are recorded as failed, with a traceback.

    Args:
        algorithms: name -> mean error in mm (default :data:`SYNTHETIC_MEANS`).
        layout_effect_mm: layout -> additive error in mm (default: "39" is 10 mm better
            than "28").
        rng_seed: seed of the ``numpy.random.Generator`` that draws all the noise.
    """
    rng = np.random.default_rng(rng_seed)
    algos = dict(SYNTHETIC_MEANS if algorithms is None else algorithms)
    lay = (
        {"28": 0.0, "39": -10.0, "51": -5.0} if layout_effect_mm is None else dict(layout_effect_mm)
    )
    difficulty = {(s, sd): float(rng.normal(0.0, 15.0)) for s in sequences for sd in seeds}
    frames = np.arange(n_frames)
    trend = 10.0 * np.sin(frames / max(n_frames, 1) * np.pi)
    ok_parts: list[dict[str, np.ndarray]] = []
    failed_rows: list[dict[str, object]] = []
    i_run = 0
    for alg, mean in algos.items():
        options = json.dumps({"name": alg})
        for layout in layouts:
            for budget in budgets:
                for seq in sequences:
                    for seed in seeds:
                        run_id = f"{alg}-{layout}-{budget}-{seq}-{seed}"
                        base = {
                            "algorithm": alg,
                            "options": options,
                            "layout": str(layout),
                            "budget": int(budget),
                            "sequence": seq,
                            "seed": int(seed),
                            "run_id": run_id,
                        }
                        i_run += 1
                        if i_run <= n_failed:
                            tb = (
                                "Traceback (most recent call last):\n"
                                '  File "runner.py", line 1, in run\n'
                                f"RuntimeError: synthetic failure of {run_id}"
                            )
                            failed_rows.append(
                                {
                                    **base,
                                    "frame": -1,
                                    "error_mm": np.nan,
                                    "fitness": np.nan,
                                    "evaluations": 0,
                                    "wall_s": np.nan,
                                    "status": "failed",
                                    "traceback": tb,
                                }
                            )
                            continue
                        err = (
                            mean
                            + lay.get(str(layout), 0.0)
                            + budget_effect_mm * np.log2(budget / 500.0)
                            + difficulty[(seq, seed)]
                            + trend
                            + rng.normal(0.0, noise_mm, n_frames)
                        )
                        err = np.maximum(err, 1.0)
                        if nan_every:
                            err[frames % nan_every == nan_every - 1] = np.nan
                        wall = budget * 2.0e-4 * (1.0 + 0.1 * rng.random(n_frames))
                        part = {k: np.repeat(np.asarray(v), n_frames) for k, v in base.items()}
                        part.update(
                            frame=frames,
                            error_mm=err,
                            fitness=np.nan_to_num(err, nan=50.0) / 100.0,
                            evaluations=np.full(n_frames, int(budget)),
                            wall_s=wall,
                            status=np.repeat("ok", n_frames),
                            traceback=np.repeat("", n_frames),
                        )
                        ok_parts.append(part)
    cols = [*REQUIRED_COLUMNS, "traceback"]
    data = {c: np.concatenate([p[c] for p in ok_parts]) for c in cols} if ok_parts else {}
    out = pd.DataFrame(data, columns=cols)
    if failed_rows:
        out = pd.concat([pd.DataFrame(failed_rows, columns=cols), out], ignore_index=True)
    return out
