"""The paper's three findings, tested on a results table (schema: :mod:`mocap_gym.bench.schema`).

The paper (its abstract and section 6) claims that (i) every evolutionary algorithm beats its
particle-filter counterpart, (ii) the 39-DOF model beats the 28-DOF one, and (iii) the
hierarchical version of each evolutionary algorithm beats its holistic version.
:func:`paper_pairs` lists the pairs that test them, :func:`wilcoxon_pairs` runs Wilcoxon's
signed-rank test (:func:`mocap_gym.bench.nonparametric.wilcoxon_signed_rank`) on each pair's
run errors matched per problem (see :mod:`mocap_gym.bench.aggregate`), and
:func:`evaluate_findings` gives a verdict per finding, Holm-adjusted within it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd

from mocap_gym.bench.aggregate import order_algorithms, problem_table, run_summary
from mocap_gym.bench.nonparametric import holm_adjust, wilcoxon_signed_rank
from mocap_gym.bench.schema import (
    by_protocol,
    validate_results,
)

__all__ = [
    "FINDINGS",
    "HIERARCHICAL_COUNTERPART",
    "PF_COUNTERPART",
    "Pair",
    "evaluate_findings",
    "findings_by_protocol",
    "paper_pairs",
    "verdict_flips",
    "wilcoxon_pairs",
]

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

#: The paper's three findings, in the order of its abstract.
FINDINGS: Mapping[str, str] = {
    "ea_beats_pf": "every evolutionary algorithm beats its particle-filter counterpart",
    "dof39_beats_dof28": "the 39-DOF model beats the 28-DOF one (evolutionary algorithms)",
    "hierarchical_beats_holistic": "hierarchical beats holistic for every evolutionary algorithm",
}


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
    return pd.DataFrame([_wilcoxon_row(runs, pair, alpha) for pair in pairs])


def _wilcoxon_row(runs: pd.DataFrame, pair: Pair, alpha: float) -> dict[str, object]:
    """One row of :func:`wilcoxon_pairs` from the per-run errors ``runs``."""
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
        return row
    ea = table[pair.a].to_numpy()
    eb = table[pair.b].to_numpy()
    res = wilcoxon_signed_rank(ea, eb)
    row.update(
        n=res.n,
        n_nonzero=res.n_nonzero,
        median_diff_mm=res.median_diff,
        mean_a_mm=float(ea.mean()),
        mean_b_mm=float(eb.mean()),
        statistic=res.statistic,
        p_value=res.p_value,
        r_plus=res.r_lower,  # a has the lower error: a is better
        r_minus=res.r_higher,
    )
    if res.n_nonzero == 0:
        row.update(better="tie", note="all differences are zero")
        return row
    r_plus, r_minus = res.r_lower, res.r_higher
    better = pair.a if r_plus > r_minus else (pair.b if r_minus > r_plus else "tie")
    row.update(better=better, significant=bool(res.p_value <= alpha))
    if res.n_nonzero < 6:
        row["note"] = f"only {res.n_nonzero} non-zero differences: p cannot reach 0.05"
    return row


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
        n_contradict, max_p_holm, verdict, reason, details, median_diff_mm`` where ``details``
        lists ``pair (better, p_holm, median diff)`` and ``median_diff_mm`` (the finding's
        effect) is the median over its tested pairs of each pair's median paired difference
        error_a − error_b in mm (negative: the direction the paper claims; NaN when no pair
        was tested or ``wilcoxon`` has no ``median_diff_mm`` column).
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
            "median_diff_mm": np.nan,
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
            diffs = (
                tested["median_diff_mm"].to_numpy(np.float64)
                if "median_diff_mm" in tested.columns
                else np.full(len(tested), np.nan)
            )
            if np.isfinite(diffs).any():
                row["median_diff_mm"] = float(np.nanmedian(diffs))
            row["details"] = "; ".join(
                f"{name} ({better or 'tie'}, p_holm={p:.3g}"
                + (f", median {d:+.1f} mm)" if np.isfinite(d) else ")")
                for name, better, p, d in zip(
                    tested["pair"], tested["better"], p_holm, diffs, strict=True
                )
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


def _holm_within_findings(wilcoxon: pd.DataFrame) -> pd.Series:
    """Holm-adjusted p of each tested pair within its finding (NaN: untested or no finding),
    as :func:`evaluate_findings` adjusts them."""
    out = pd.Series(np.nan, index=wilcoxon.index, dtype=np.float64)
    for key in FINDINGS:
        tested = wilcoxon.index[(wilcoxon["finding"] == key) & wilcoxon["p_value"].notna()]
        if len(tested):
            out[tested] = holm_adjust(wilcoxon.loc[tested, "p_value"].to_numpy())
    return out


def findings_by_protocol(
    df: pd.DataFrame, alpha: float = 0.05
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The paper's findings tested within each tracking protocol of the results.

    The results are split by their ``protocol`` column (results without one are one protocol,
    :data:`~mocap_gym.bench.schema.DEFAULT_PROTOCOL`); on each part the paper's pairs present
    are tested (:func:`paper_pairs`, :func:`wilcoxon_pairs`) and each finding gets its verdict
    (:func:`evaluate_findings`: holds, contradicted, not significant, partly, not testable).

    Args:
        df: results, one row per (run, frame) (schema: :mod:`mocap_gym.bench.schema`).
        alpha: significance level of the Holm-adjusted p-values.

    Returns:
        ``(findings, pairs)``. ``findings``: one row per (finding, protocol) with the columns
        of :func:`evaluate_findings` plus ``protocol`` and ``median_diff_mm``, the median over
        the finding's tested pairs of each pair's median difference error_a − error_b in mm
        (negative: the finding's direction), in :data:`FINDINGS` order then protocol order.
        ``pairs``: the :func:`wilcoxon_pairs` rows of every protocol with ``protocol`` and
        ``p_holm`` (adjusted within the finding and protocol) columns.

    Raises:
        ValueError: ``df`` does not follow the results schema.
    """
    df = validate_results(df)
    verdicts, pairs = [], []
    for protocol, part in by_protocol(df):
        runs = run_summary(part)
        present = runs["treatment"].unique() if not runs.empty else []
        layouts = runs["layout"].unique() if not runs.empty else []
        wanted = paper_pairs(present, layouts)
        wil = wilcoxon_pairs(part, wanted, alpha=alpha) if wanted else pd.DataFrame()
        if wil.empty:
            wil = pd.DataFrame(columns=["finding", "p_value", "median_diff_mm"])
        wil = wil.assign(protocol=protocol, p_holm=_holm_within_findings(wil))
        found = evaluate_findings(wil, alpha=alpha)
        found.insert(2, "protocol", protocol)
        verdicts.append(found)
        pairs.append(wil)
    if not verdicts:
        return pd.DataFrame(), pd.DataFrame()
    order = {key: i for i, key in enumerate(FINDINGS)}
    table = pd.concat(verdicts, ignore_index=True)
    table = table.sort_values("finding", key=lambda s: s.map(order), kind="stable")
    pairs = [p for p in pairs if not p.empty]
    return table.reset_index(drop=True), (
        pd.concat(pairs, ignore_index=True) if pairs else pd.DataFrame()
    )


#: verdicts that decide nothing about a protocol: a finding without pairs in it
_UNTESTED = ("not testable",)


def verdict_flips(
    table: pd.DataFrame, protocols: Mapping[str, object] | None = None
) -> pd.DataFrame:
    """Which protocol choices flip a finding's verdict.

    Args:
        table: the findings of :func:`findings_by_protocol` (one row per finding and protocol).
        protocols: name → :class:`~mocap_gym.problem.protocol.Protocol` of the protocols in
            ``table`` (default: the named ones, :data:`mocap_gym.problem.PROTOCOLS`); a name
            missing from it is a custom protocol whose choices are not known here.

    Returns:
        One row per finding and pair of protocols (in ``table``'s order) whose tested verdicts
        differ: ``finding``, ``protocol_a``, ``verdict_a``, ``protocol_b``, ``verdict_b``,
        ``n_choices`` (how many choices differ; -1: unknown) and ``choices`` (each
        ``"key: a → b"``, ``"; "``-joined). Empty (with those columns) when no verdict flips.
    """
    from mocap_gym.problem.protocol import PROTOCOLS, protocol_differences

    known = PROTOCOLS if protocols is None else protocols
    columns = [
        "finding",
        "protocol_a",
        "verdict_a",
        "protocol_b",
        "verdict_b",
        "n_choices",
        "choices",
    ]
    rows = []
    if table is None or table.empty:
        return pd.DataFrame(columns=columns)
    for finding in dict.fromkeys(table["finding"]):
        part = table[(table["finding"] == finding) & ~table["verdict"].isin(_UNTESTED)]
        recs = list(zip(part["protocol"], part["verdict"], strict=True))
        for i, (pa, va) in enumerate(recs):
            for pb, vb in recs[i + 1 :]:
                if va == vb:
                    continue
                a, b = known.get(pa), known.get(pb)
                diff = protocol_differences(a, b) if a is not None and b is not None else None
                rows.append(
                    {
                        "finding": finding,
                        "protocol_a": pa,
                        "verdict_a": va,
                        "protocol_b": pb,
                        "verdict_b": vb,
                        "n_choices": -1 if diff is None else len(diff),
                        "choices": "unknown (a custom protocol)"
                        if diff is None
                        else "; ".join(diff),
                    }
                )
    return pd.DataFrame(rows, columns=columns)
