"""Protocols against a baseline protocol: the ablation table of a results folder.

When a results folder holds several tracking protocols (an ablation of the tracking aids, say,
``examples/aids_ablation_real.toml``), each protocol is compared with a *baseline* (``fair``
when present, else the first protocol in sorted order) algorithm by algorithm and budget. A
*pair* is the same (algorithm, options, layout, budget, sequence, seed) run under both; its
difference is error(protocol) − error(baseline) of the runs' mean errors (mm, eq. 20; negative:
the protocol helps). Per (protocol, algorithm, budget): the number of pairs, both mean errors,
the mean and median difference, how many pairs the protocol improves and worsens, a two-sided
Wilcoxon signed-rank p, Holm-adjusted over every row of the table, the verdict at α, and the
wall time per frame of both (s) with their ratio. A row ``all`` per (protocol, budget) pools
the algorithms. With ``paired_seeds = true`` in the grid the two runs of a pair share their rng
seed, so a difference is the protocol's and not the draw's.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mocap_gym.bench.aggregate import order_algorithms, run_summary
from mocap_gym.bench.markdown import fmt_p, markdown_table
from mocap_gym.bench.nonparametric import holm_adjust, wilcoxon_signed_rank
from mocap_gym.bench.schema import PROTOCOL, RUN_KEYS, by_protocol, protocols

__all__ = ["baseline_protocol", "protocol_comparison", "protocol_comparison_section"]

COLUMNS = (
    "protocol",
    "algorithm",
    "budget",
    "n_pairs",
    "baseline_error_mm",
    "error_mm",
    "mean_diff_mm",
    "median_diff_mm",
    "n_better",
    "n_worse",
    "p",
    "p_holm",
    "verdict",
    "baseline_wall_s_per_frame",
    "wall_s_per_frame",
    "wall_ratio",
)


def baseline_protocol(names: list[str]) -> str:
    """``fair`` when among ``names``, else the first of them in sorted order."""
    if not names:
        raise ValueError("no protocols to compare")
    return "fair" if "fair" in names else sorted(names)[0]


def _runs(df: pd.DataFrame) -> pd.DataFrame:
    runs = [
        run_summary(part.drop(columns=[PROTOCOL])).assign(protocol=name)
        for name, part in by_protocol(df)
    ]
    return pd.concat(runs, ignore_index=True) if runs else pd.DataFrame()


def _row(protocol: str, algorithm: str, budget: int, m: pd.DataFrame) -> dict:
    d = (m["error_mm"] - m["error_mm_base"]).to_numpy()
    p = wilcoxon_signed_rank(m["error_mm"].to_numpy(), m["error_mm_base"].to_numpy()).p_value
    wall, wall_base = float(m["wall_s"].mean()), float(m["wall_s_base"].mean())
    return {
        "protocol": protocol,
        "algorithm": algorithm,
        "budget": int(budget),
        "n_pairs": len(m),
        "baseline_error_mm": float(m["error_mm_base"].mean()),
        "error_mm": float(m["error_mm"].mean()),
        "mean_diff_mm": float(d.mean()),
        "median_diff_mm": float(np.median(d)),
        "n_better": int((d < 0).sum()),
        "n_worse": int((d > 0).sum()),
        "p": float(p),
        "baseline_wall_s_per_frame": wall_base,
        "wall_s_per_frame": wall,
        "wall_ratio": wall / wall_base if wall_base > 0 else float("nan"),
    }


def protocol_comparison(
    df: pd.DataFrame, alpha: float = 0.05, baseline: str | None = None
) -> pd.DataFrame:
    """The table of the module docstring (one row per protocol × algorithm × budget, plus the
    pooled ``all`` rows). Empty when the results hold fewer than two protocols.

    ValueError when ``baseline`` is not one of the results' protocols or ``alpha`` is not in
    (0, 1).
    """
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    names = protocols(df)
    if len(names) < 2:
        return pd.DataFrame(columns=list(COLUMNS))
    base = baseline_protocol(names) if baseline is None else baseline
    if base not in names:
        raise ValueError(f"baseline protocol {base!r} is not in the results; they hold {names}")
    runs = _runs(df).dropna(subset=["error_mm"])
    keys = list(RUN_KEYS)
    ref = runs[runs["protocol"] == base][[*keys, "error_mm", "wall_s"]]
    rows = []
    for name in [n for n in names if n != base]:
        m = runs[runs["protocol"] == name].merge(ref, on=keys, suffixes=("", "_base"))
        if m.empty:
            continue
        for (algorithm, budget), part in m.groupby(["algorithm", "budget"], sort=True):
            rows.append(_row(name, str(algorithm), int(budget), part))
        for budget, part in m.groupby("budget", sort=True):
            rows.append(_row(name, "all", int(budget), part))
    out = pd.DataFrame(rows, columns=[c for c in COLUMNS if c not in ("p_holm", "verdict")])
    if out.empty:
        return pd.DataFrame(columns=list(COLUMNS))
    out["p_holm"] = holm_adjust(out["p"].to_numpy())
    sig = out["p_holm"] < alpha
    out["verdict"] = np.where(
        sig & (out["median_diff_mm"] < 0),
        "better",
        np.where(sig & (out["median_diff_mm"] > 0), "worse", "not significant"),
    )
    order = {a: i for i, a in enumerate([*order_algorithms(out["algorithm"]), "all"])}
    out = out.sort_values(
        ["budget", "protocol", "algorithm"],
        key=lambda s: s.map(order) if s.name == "algorithm" else s,
    )
    out = out[list(COLUMNS)].reset_index(drop=True)
    out.attrs["baseline"] = base
    return out


def protocol_comparison_section(table: pd.DataFrame, alpha: float = 0.05) -> list[str]:
    """The report's section for :func:`protocol_comparison`'s table (empty: no lines)."""
    if table.empty:
        return []
    base = table.attrs.get("baseline")
    wide = table.assign(
        cell=[
            f"{r.error_mm:.1f} ({r.mean_diff_mm:+.1f}; {r.n_better}/{r.n_pairs} better; "
            f"p_holm {fmt_p(r.p_holm)}{'' if r.verdict == 'not significant' else ', ' + r.verdict})"
            for r in table.itertuples()
        ]
    )
    lines = [
        "## Protocols against the baseline",
        "",
        "Each protocol's runs paired with the baseline protocol's runs of the same (algorithm, "
        "layout, budget, sequence, seed). Cell: mean error (mm) under the protocol (its mean "
        "difference to the baseline; how many of the pairs it improves; the Wilcoxon "
        f"signed-rank p, Holm-adjusted over the whole table, α = {alpha}). Columns `wall s / "
        "frame`: mean over the protocol's runs. Full table: `tables/protocols.csv`.",
        "",
    ]
    if base:
        lines[-2] = f"Baseline: `{base}`. " + lines[-2]
    for budget, part in wide.groupby("budget", sort=True):
        algos = list(dict.fromkeys(part["algorithm"]))
        grid = part.pivot(index="protocol", columns="algorithm", values="cell")[algos]
        base_row = part.drop_duplicates("algorithm").set_index("algorithm")
        wall = part.pivot(index="protocol", columns="algorithm", values="wall_s_per_frame")
        grid["wall s / frame"] = wall["all"].map(lambda x: f"{x:.2f}")
        head = {a: f"{base_row.loc[a, 'baseline_error_mm']:.1f}" for a in algos}
        head["wall s / frame"] = f"{base_row.loc['all', 'baseline_wall_s_per_frame']:.2f}"
        grid.loc[f"{base or 'baseline'} (baseline)"] = pd.Series(head)
        grid = grid.loc[[grid.index[-1], *grid.index[:-1]]]
        lines += [f"**{budget} evaluations per frame**", "", markdown_table(grid, index=True), ""]
    return lines
