"""Generic non-parametric tests: Friedman with the Iman–Davenport correction, Holm's step-down
adjustment and post-hoc against a control, and Wilcoxon's signed-rank test on paired values.

These are the tests of the paper's section 5.4 and of the protocol it cites (Demšar 2006;
García et al. 2009). They know nothing of tracking: they take tables (problems × algorithms,
lower is better) or paired arrays. :mod:`mocap_gym.bench.findings` applies them to results.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats as sps

__all__ = [
    "FriedmanResult",
    "HolmResult",
    "SignedRankResult",
    "friedman_iman_davenport",
    "holm_adjust",
    "holm_vs_control",
    "wilcoxon_signed_rank",
]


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


@dataclass(frozen=True)
class SignedRankResult:
    """Wilcoxon signed-rank test of paired values ``x`` against ``y`` (lower is better).

    Attributes:
        n: pairs; n_nonzero: pairs with ``x != y`` (zero differences are discarded, Wilcoxon's
            method, scipy ``zero_method="wilcox"``).
        statistic: scipy's statistic, min(R+, R−); p_value: two-sided.
        r_lower: rank sum of the pairs where ``x < y``; r_higher: where ``x > y``.
        median_diff: median of ``x − y`` over all pairs (zeros included).
    """

    n: int
    n_nonzero: int
    statistic: float
    p_value: float
    r_lower: float
    r_higher: float
    median_diff: float


def wilcoxon_signed_rank(x: np.ndarray, y: np.ndarray) -> SignedRankResult:
    """Two-sided Wilcoxon signed-rank test on the differences ``x − y`` (shape ``(n,)`` each).

    All differences zero gives statistic 0 and p = 1 (no evidence of a difference).

    Raises:
        ValueError: ``x`` and ``y`` are not 1-D of the same length ≥ 1, or hold NaN.
    """
    xa = np.asarray(x, dtype=np.float64)
    ya = np.asarray(y, dtype=np.float64)
    if xa.ndim != 1 or xa.shape != ya.shape or xa.size == 0:
        raise ValueError(
            f"expected two 1-D arrays of the same length >= 1, got shapes {xa.shape}, {ya.shape}"
        )
    d = xa - ya
    if np.isnan(d).any():
        raise ValueError(f"paired values hold {int(np.isnan(d).sum())} NaN differences")
    nz = d[d != 0]
    median = float(np.median(d))
    if nz.size == 0:
        return SignedRankResult(int(d.size), 0, 0.0, 1.0, 0.0, 0.0, median)
    ranks = sps.rankdata(np.abs(nz), method="average")
    r_lower, r_higher = float(ranks[nz < 0].sum()), float(ranks[nz > 0].sum())
    res = sps.wilcoxon(nz, zero_method="wilcox", alternative="two-sided")
    return SignedRankResult(
        int(d.size),
        int(nz.size),
        float(res.statistic),
        float(res.pvalue),
        r_lower,
        r_higher,
        median,
    )
