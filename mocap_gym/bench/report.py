"""Markdown + PNG + CSV report of a benchmark results frame.

:func:`write_report` is what ``python -m mocap_gym.bench report DIR`` calls on the results it
loads. It is a pure function of the DataFrame (schema in :mod:`mocap_gym.bench.schema`) and
writes, under ``out_dir``::

    report.md            the report
    tables/*.csv         every table of the report, in full
    figures/*.png        box plots (paper Fig. 7), error along the sequence, error vs budget,
                         error vs wall time (drawn by :mod:`mocap_gym.bench.figures`)

:func:`write_report` writes one section after the other, each by its own function
(``_data_section``, ``_findings_section``, ... ``_failed_section``), which returns the section's
Markdown lines and writes the section's tables.

**Blocking.** The Friedman test and Holm's post-hoc rank the algorithms within each problem
(layout, budget, sequence, seed), using the run's mean error over its valid frames; they are
run over all problems and separately within each (layout, budget). Problems where some
algorithm has no valid run are dropped (counted in the report). The Wilcoxon pairs are
matched on the same problems (see :func:`mocap_gym.bench.findings.wilcoxon_pairs`). Any test
that the data cannot support (one algorithm, one problem, a missing layout) is skipped and
the report says why.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from mocap_gym.bench import figures as fig
from mocap_gym.bench import schema
from mocap_gym.bench.aggregate import (
    order_algorithms,
    problem_table,
    run_summary,
    summary_table,
    treatment_labels,
)
from mocap_gym.bench.findings import (
    FINDINGS,
    evaluate_findings,
    findings_by_protocol,
    paper_pairs,
    verdict_flips,
    wilcoxon_pairs,
)
from mocap_gym.bench.markdown import fmt_cell as _fmt
from mocap_gym.bench.markdown import fmt_p as _p
from mocap_gym.bench.markdown import markdown_table
from mocap_gym.bench.nonparametric import friedman_iman_davenport, holm_vs_control
from mocap_gym.bench.protocol_compare import protocol_comparison, protocol_comparison_section
from mocap_gym.bench.report_references import (
    mask_quality_section,
    reference_section,
    tracking_shown_section,
)
from mocap_gym.bench.report_references import tracked_references as _tracked_references

__all__ = ["markdown_table", "write_report"]


# --------------------------------------------------------------------------------------------
# Friedman blocks
# --------------------------------------------------------------------------------------------
def _friedman_block(
    runs: pd.DataFrame, block: str, alpha: float
) -> tuple[dict[str, object], pd.DataFrame, pd.DataFrame, str]:
    """Friedman + Holm over ``runs``; returns (summary row, ranks, holm table, markdown)."""
    row: dict[str, object] = {"block": block, "n_problems": 0, "k": 0, "n_dropped": 0}
    table, dropped = problem_table(runs) if not runs.empty else (pd.DataFrame(), 0)
    row.update(n_problems=len(table), k=table.shape[1], n_dropped=dropped)
    try:
        fr = friedman_iman_davenport(table)
        holm = holm_vs_control(table, alpha=alpha)
    except ValueError as exc:
        row["skipped"] = str(exc)
        return row, pd.DataFrame(), pd.DataFrame(), f"_Skipped: {exc}._\n"
    row.update(
        chi2=fr.chi2,
        chi2_p=fr.chi2_p,
        f_statistic=fr.f_statistic,
        df1=fr.df1,
        df2=fr.df2,
        f_p=fr.f_p,
        best=fr.best,
        all_tied=fr.all_tied,
        skipped="",
    )
    ranks = fr.average_ranks.rename("average_rank").rename_axis("treatment").reset_index()
    ranks.insert(0, "block", block)
    ht = holm.table.copy()
    ht.insert(0, "control", holm.control)
    ht.insert(0, "block", block)
    verdict = "differ significantly" if fr.f_p <= alpha else "do not differ significantly"
    md = [
        f"{fr.n} problems × {fr.k} algorithms"
        + (f" ({dropped} incomplete problem(s) dropped)" if dropped else "")
        + f". Friedman χ² = {fr.chi2:.4g} (p = {_p(fr.chi2_p)}); Iman–Davenport "
        f"F({fr.df1}, {fr.df2}) = {_fmt(fr.f_statistic)} (p = {_p(fr.f_p)}): the algorithms "
        f"{verdict} at α = {alpha}."
        + (" Every problem tied all algorithms." if fr.all_tied else ""),
        "",
        "Average ranks (1 = best):",
        "",
        markdown_table(
            fr.average_ranks.sort_values().rename_axis("algorithm").reset_index(name="rank")
        ),
        f"Holm post-hoc against the best-ranked **{holm.control}** "
        f"(z = (R_i − R_0)/{holm.se:.4g}; two-sided p; reject at α = {alpha}):",
        "",
        markdown_table(ht.drop(columns=["block", "control"])),
    ]
    return row, ranks, ht, "\n".join(md)


# --------------------------------------------------------------------------------------------
# The report
# --------------------------------------------------------------------------------------------
def _finding_requirement(key: str, treatments: list[str], layouts: list[str]) -> str:
    if key == "ea_beats_pf":
        return (
            "needs an evolutionary algorithm (cmaes, de, pso, h-cmaes, h-de, h-pso) and its "
            f"particle-filter counterpart (apf, psapf); present: {', '.join(treatments)}"
        )
    if key == "dof39_beats_dof28":
        return f"needs layouts 28 and 39; present: {', '.join(layouts)}"
    return (
        "needs a hierarchical EA and its holistic version (h-cmaes/cmaes, h-de/de, h-pso/pso); "
        f"present: {', '.join(treatments)}"
    )


@dataclass(frozen=True)
class _Inputs:
    """What every section of the report reads: the validated results and their summaries."""

    df: pd.DataFrame
    frames: pd.DataFrame  # ok frame rows with a ``treatment`` column
    runs: pd.DataFrame  # :func:`mocap_gym.bench.aggregate.run_summary`
    failed: pd.DataFrame  # :func:`mocap_gym.bench.schema.failed_runs`
    treatments: list[str]
    layouts: list[str]
    budgets: list[int]
    sequences: list[str]
    seeds: list[int]
    alpha: float
    protocols: list[str]
    wilcoxon: pd.DataFrame  # the paper's pairs present (empty: none), per protocol if several
    by_protocol: pd.DataFrame | None  # findings x protocol when there are several protocols
    references: pd.DataFrame | None
    tables: Path
    figures: Path


def write_report(
    df: pd.DataFrame,
    out_dir: str | Path,
    title: str = "mocap_gym benchmark report",
    alpha: float = 0.05,
    references: pd.DataFrame | None = None,
    left_out: Sequence[str] = (),
    anytime: pd.DataFrame | None = None,
    mask_quality: pd.DataFrame | None = None,
) -> Path:
    """Write the benchmark report for the results ``df`` into ``out_dir``.

    Args:
        df: results, one row per (run, frame) (schema: :mod:`mocap_gym.bench.schema`).
        out_dir: folder to write to (created; existing report files are overwritten).
        title: first heading of the report.
        alpha: significance level of every test.
        references: per-frame reference floors of the grid's sequences
            (:func:`mocap_gym.bench.reference.reference_table`), or None to leave their
            section out.
        left_out: one line per results file left out of ``df`` and why
            (:attr:`mocap_gym.bench.results_folder.StoredResults.problems`), listed under Data.
        anytime: the anytime logs of the runs (:func:`mocap_gym.bench.anytime.read_ioh`), or
            None; when given, the figures gain a fixed-budget and a fixed-target ECDF view.
        mask_quality: per sequence, the masks against the exact silhouettes
            (:func:`mocap_gym.bench.reference.mask_quality_table`), or None to leave its
            section out.

    Returns:
        Path of ``out_dir/report.md``. Tables go to ``out_dir/tables``, figures to
        ``out_dir/figures``.

    Raises:
        ValueError: ``df`` does not follow the results schema, or ``alpha`` is not in (0, 1).
    """
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    out = Path(out_dir)
    inp = _prepare(df, out, alpha, references)
    md: list[str] = [f"# {title}", ""]
    md += _protocol_lines(inp)
    md += _data_section(inp, left_out)
    md += _findings_section(inp)
    if references is not None:
        md += tracking_shown_section(inp.frames, references, inp.tables)
    md += _protocol_comparison_section(inp)
    md += _summary_section(inp)
    if references is not None:
        md += reference_section(inp.frames, references, inp.tables)
    if mask_quality is not None:
        md += mask_quality_section(mask_quality, inp.tables)
    md += _friedman_section(inp)
    md += _wilcoxon_section(inp)
    md += _figures_section(inp)
    if anytime is not None:
        md += _anytime_section(anytime, inp.figures)
    md += _failed_section(inp)
    path = out / "report.md"
    path.write_text("\n".join(md), encoding="utf-8")
    return path


def _prepare(df: pd.DataFrame, out: Path, alpha: float, references: pd.DataFrame | None) -> _Inputs:
    """Validate ``df``, create the output folders and summarise the results once."""
    df = schema.validate_results(df)
    tables, figures = out / "tables", out / "figures"
    tables.mkdir(parents=True, exist_ok=True)
    figures.mkdir(parents=True, exist_ok=True)
    frames = schema.ok_frames(df)
    frames["treatment"] = treatment_labels(frames) if not frames.empty else []
    runs = run_summary(df)
    failed = schema.failed_runs(df)
    have = not runs.empty
    treatments = order_algorithms(runs["treatment"]) if have else []
    layouts = sorted(runs["layout"].unique()) if have else []
    protocols = schema.protocols(df)
    if len(protocols) > 1:
        by_protocol, wilcoxon = findings_by_protocol(df, alpha=alpha)
    else:
        by_protocol, wilcoxon = None, _paper_wilcoxon(df, treatments, layouts, alpha)
    return _Inputs(
        df=df,
        frames=frames,
        runs=runs,
        failed=failed,
        treatments=treatments,
        layouts=layouts,
        budgets=sorted(int(b) for b in runs["budget"].unique()) if have else [],
        sequences=sorted(runs["sequence"].unique()) if have else [],
        seeds=sorted(int(s) for s in runs["seed"].unique()) if have else [],
        alpha=alpha,
        protocols=protocols,
        wilcoxon=wilcoxon,
        by_protocol=by_protocol,
        references=references,
        tables=tables,
        figures=figures,
    )


def _protocol_lines(inp: _Inputs) -> list[str]:
    """The first lines: the tracking protocol(s) the results were measured under."""
    from mocap_gym.problem import PROTOCOLS

    names = inp.protocols or ["paper"]
    lines = []
    for name in names:
        known = PROTOCOLS.get(name)
        what = known.description if known else "a custom protocol (its content is in grid.json)"
        lines.append(f"**Tracking protocol `{name}`**: {what} (`docs/protocols.md`).")
    return [*lines, ""]


def _data_section(inp: _Inputs, left_out: Sequence[str] = ()) -> list[str]:
    """What the results hold, and the units of the analysis; writes runs and failed runs."""
    inp.runs.to_csv(inp.tables / "runs.csv", index=False)
    inp.failed.to_csv(inp.tables / "failed_runs.csv", index=False)
    frames = inp.frames
    n_valid = int(frames["error_mm"].notna().sum()) if not frames.empty else 0
    md = [
        "## Data",
        "",
        f"- runs: {len(inp.runs)} ok, {len(inp.failed)} failed; frames with valid error: "
        f"{n_valid} of {len(frames)}",
        f"- algorithms: {', '.join(inp.treatments) or '–'}",
        f"- layouts (DOF): {', '.join(inp.layouts) or '–'}; budgets (evaluations per frame): "
        f"{', '.join(map(str, inp.budgets)) or '–'}",
        f"- sequences: {', '.join(inp.sequences) or '–'}; seeds: {len(inp.seeds)}",
        "",
        "Units: errors in mm (paper Eq. 20), lower is better. A run's error is the mean over "
        "its frames with valid ground truth. The Friedman/Holm block and the Wilcoxon unit of "
        "pairing is a *problem* = (layout, budget, sequence, seed) — for the 39-vs-28-DOF "
        "pairs, (algorithm, budget, sequence, seed) — so algorithms are ranked across "
        "sequences and seeds as in the paper. Tables in full: `tables/*.csv`.",
        "",
    ]
    if left_out:
        md += [
            f"**{len(left_out)} results file(s) left out** (damaged, foreign or duplicates; a "
            "run is counted once):",
            "",
            *[f"- {_fmt(line)}" for line in left_out],
            "",
        ]
    if inp.runs.empty:
        md += ["**No successful run: nothing to analyse.**", ""]
    return md


def _paper_wilcoxon(
    df: pd.DataFrame, treatments: list[str], layouts: list[str], alpha: float
) -> pd.DataFrame:
    """The Wilcoxon tests of the paper's pairs present in the results (empty: none)."""
    pairs = paper_pairs(treatments, layouts)
    return wilcoxon_pairs(df, pairs, alpha=alpha) if pairs else pd.DataFrame()


def _findings_section(inp: _Inputs) -> list[str]:
    """The verdict on each of the paper's findings; writes the Wilcoxon and findings tables."""
    if inp.by_protocol is not None:
        return _protocol_findings_section(inp)
    wil = inp.wilcoxon
    findings = evaluate_findings(
        wil if not wil.empty else pd.DataFrame(columns=["finding", "p_value"]), alpha=inp.alpha
    )
    for i, r in findings.iterrows():
        if r["n_pairs"] == 0:
            findings.loc[i, "reason"] = _finding_requirement(
                r["finding"], inp.treatments, inp.layouts
            )
    wil.to_csv(inp.tables / "wilcoxon.csv", index=False)
    findings.to_csv(inp.tables / "findings.csv", index=False)
    md = ["## Findings", ""]
    md.append(
        "The paper's three findings, tested here by Wilcoxon signed-rank tests on the pairs "
        f"below; p-values Holm-adjusted within each finding; α = {inp.alpha}."
    )
    md.append("")
    for _, r in findings.iterrows():
        line = f"- **{r['description']}**: **{r['verdict']}**"
        if r["n_tested"]:
            effect = (
                f"effect: median paired difference {float(r['median_diff_mm']):.1f} mm "
                "(the median over its pairs of error(first) − error(second); negative: the "
                "paper's direction); "
                if pd.notna(r["median_diff_mm"])
                else ""
            )
            line += (
                f" — {effect}{r['n_support']} of {r['n_tested']} pairs significantly support "
                f"it, {r['n_contradict']} contradict it; largest Holm p = "
                f"{_p(r['max_p_holm'])}. Pairs: {r['details']}."
            )
        if r["reason"]:
            line += f" ({r['reason']}.)" if not r["n_tested"] else f" Note: {r['reason']}."
        md.append(line)
    md.append("")
    return md


def _protocol_findings_section(inp: _Inputs) -> list[str]:
    """Several protocols: the table finding × protocol, each finding tested within each."""
    table = inp.by_protocol
    inp.wilcoxon.to_csv(inp.tables / "wilcoxon.csv", index=False)
    table.to_csv(inp.tables / "findings.csv", index=False)

    def cell(r: pd.Series) -> str:
        if not r["n_tested"]:
            return str(r["verdict"])
        return (
            f"{r['verdict']} (Holm p ≤ {_p(r['max_p_holm'])}, "
            f"median diff {_fmt(float(r['median_diff_mm']))} mm)"
        )

    wide = (
        table.assign(cell=table.apply(cell, axis=1))
        .pivot(index="finding", columns="protocol", values="cell")
        .reindex(index=list(FINDINGS), columns=inp.protocols)
    )
    wide.index = [FINDINGS[k] for k in wide.index]
    wide = wide.rename_axis("finding").reset_index()
    return [
        "## Findings across tracking protocols",
        "",
        f"The results hold {len(inp.protocols)} tracking protocols; each of the paper's "
        "three findings is tested within each protocol by Wilcoxon signed-rank tests on its "
        "pairs, p-values Holm-adjusted within the finding and protocol; "
        f"α = {inp.alpha}. Cell: the verdict, the largest Holm p of the finding's pairs and "
        "the median over its pairs of the median difference error(first) − error(second) in "
        "mm (negative: the finding's direction). Algorithms elsewhere in the report are "
        "labelled `name@protocol`. Pairs: `tables/wilcoxon.csv`; verdicts: "
        "`tables/findings.csv`.",
        "",
        markdown_table(wide.fillna("–")),
        "",
        *_verdict_flips_lines(table, inp.tables),
    ]


def _verdict_flips_lines(table: pd.DataFrame, tables: Path) -> list[str]:
    """Which protocol choices flip a finding's verdict; writes ``tables/verdict_flips.csv``."""
    flips = verdict_flips(table)
    flips.to_csv(tables / "verdict_flips.csv", index=False)
    md = ["### Protocol choices that flip a verdict", ""]
    if flips.empty:
        return [*md, "No finding's verdict differs between the protocols.", ""]
    shown = pd.DataFrame(
        {
            "verdicts": [
                f"{r.protocol_a}: {r.verdict_a} → {r.protocol_b}: {r.verdict_b}"
                for r in flips.itertuples()
            ],
            "finding": [FINDINGS[k] for k in flips["finding"]],
            "choices that differ": [
                c if n <= 8 else f"{n} choices (`tables/verdict_flips.csv`)"
                for c, n in zip(flips["choices"], flips["n_choices"], strict=True)
            ],
        }
    )
    return [
        *md,
        "Each pair of protocols under which a finding's verdict differs, with the protocol "
        "choices (fields of `docs/protocols.md`) in which the two differ: one of them, or "
        "their combination, flips the verdict. All pairs with every choice: "
        "`tables/verdict_flips.csv`.",
        "",
        markdown_table(shown),
        "",
    ]


def _protocol_comparison_section(inp: _Inputs) -> list[str]:
    """Several protocols: each against the baseline (:mod:`mocap_gym.bench.protocol_compare`)."""
    if len(inp.protocols) < 2:
        return []
    table = protocol_comparison(inp.df, alpha=inp.alpha)
    table.to_csv(inp.tables / "protocols.csv", index=False)
    return protocol_comparison_section(table, alpha=inp.alpha)


def _summary_section(inp: _Inputs) -> list[str]:
    """Mean / median error per cell (with the hold column when references are given)."""
    summary = summary_table(inp.df)
    summary.to_csv(inp.tables / "summary.csv", index=False)
    md = ["## Mean and median error per algorithm × layout × budget × sequence", ""]
    if summary.empty:
        return [*md, "_No data._", ""]
    cell = summary.assign(
        cell=summary["mean_error_mm"].map("{:.1f}".format)
        + " / "
        + summary["median_error_mm"].map("{:.1f}".format)
    )
    piv = cell.pivot(index=["layout", "budget", "sequence"], columns="treatment", values="cell")
    piv = piv[[t for t in inp.treatments if t in piv.columns]].fillna("–")
    note = ""
    if inp.references is not None and not inp.frames.empty:
        hold = _hold_cells(inp.frames, inp.references)
        piv = piv.reset_index().merge(hold, on=["layout", "sequence"], how="left")
        piv = piv.set_index(["layout", "budget", "sequence"]).fillna("–")
        note = (
            " Last column: holding the runs' start pose on every frame (no tracking), "
            "same frames; see the reference floors below."
        )
    return [
        *md,
        "Cells: mean / median error per frame (mm) over all valid frames of all seeds "
        "(`tables/summary.csv` also has counts, spread and wall time)." + note,
        "",
        markdown_table(piv.reset_index()),
    ]


def _friedman_section(inp: _Inputs) -> list[str]:
    """Friedman + Holm over all problems, then within each (layout, budget)."""
    runs = inp.runs
    md = ["## Friedman test with Iman–Davenport correction and Holm post-hoc", ""]
    blocks: list[tuple[str, pd.DataFrame]] = [("all layouts and budgets", runs)]
    if len(inp.layouts) * len(inp.budgets) > 1:
        for lay in inp.layouts:
            for b in inp.budgets:
                sel = runs[(runs["layout"] == lay) & (runs["budget"] == b)]
                blocks.append((f"layout {lay}, budget {b}", sel))
    f_rows, rank_tabs, holm_tabs = [], [], []
    for name, sel in blocks:
        row, ranks, ht, text = _friedman_block(sel, name, inp.alpha)
        f_rows.append(row)
        rank_tabs.append(ranks)
        holm_tabs.append(ht)
        md += [f"### {name[0].upper() + name[1:]}", "", text, ""]
    pd.DataFrame(f_rows).to_csv(inp.tables / "friedman.csv", index=False)
    _concat(rank_tabs).to_csv(inp.tables / "average_ranks.csv", index=False)
    _concat(holm_tabs).to_csv(inp.tables / "holm.csv", index=False)
    return md


def _wilcoxon_section(inp: _Inputs) -> list[str]:
    """Every Wilcoxon pair of the paper present in the results, unadjusted."""
    wil = inp.wilcoxon
    md = ["## Wilcoxon signed-rank tests for the paper's pairs", ""]
    if wil.empty:
        reasons = "; ".join(_finding_requirement(k, inp.treatments, inp.layouts) for k in FINDINGS)
        return [*md, "_No pair could be formed: " + reasons + "._", ""]
    show = wil[
        [
            *(["protocol"] if inp.by_protocol is not None else []),
            "pair",
            "n",
            "r_plus",
            "r_minus",
            "statistic",
            "p_value",
            "median_diff_mm",
            "better",
            "significant",
            "note",
        ]
    ]
    return [
        *md,
        "n: matched problems; R+: rank sum where the first member is better, R−: where "
        "the second is; median diff = median(error first − error second), mm (negative: "
        f"first better); two-sided p; significant at α = {inp.alpha} (unadjusted).",
        "",
        markdown_table(show),
    ]


def _figures_section(inp: _Inputs) -> list[str]:
    """Box plots per budget, error along the sequence, the precision/speed trade-off."""
    frames, budgets, treatments, figures = inp.frames, inp.budgets, inp.treatments, inp.figures
    md = ["## Figures", ""]
    if frames.empty or frames["error_mm"].notna().sum() == 0:
        return [*md, "_No valid error to plot._", ""]
    md += ["### Error per sequence and algorithm (paper Fig. 7)", ""]
    for b in budgets:
        p = fig.boxplots(frames, b, treatments, figures / f"boxplot_budget{b}.png")
        md += [f"![Box plots, budget {b}](figures/{p.name})", ""]
    b_top = budgets[-1]
    p = fig.error_along_sequence(
        frames, b_top, treatments, figures / "error_along_sequence.png", inp.references
    )
    md += [
        f"### Error along the sequence (budget {b_top}, mean over seeds)",
        "",
        f"![Error along the sequence](figures/{p.name})",
        "",
    ]
    md += ["### Precision/speed trade-off", ""]
    if len(budgets) < 2:
        md += [f"_Only one budget ({budgets[0]}): the curves are single points._", ""]
    p = fig.tradeoff(inp.runs, treatments, "budget", figures / "error_vs_budget.png")
    md += [f"![Error vs budget](figures/{p.name})", ""]
    p = fig.tradeoff(inp.runs, treatments, "wall_s", figures / "error_vs_wall_time.png")
    md += [f"![Error vs wall time](figures/{p.name})", ""]
    return md


def _anytime_section(curves: pd.DataFrame, figures: Path) -> list[str]:
    """Fixed-budget and fixed-target ECDF figures from the IOHprofiler logs."""
    md = ["### Anytime behaviour within a frame (from the IOHprofiler logs)", ""]
    if curves.empty:
        return [*md, "_The anytime logs hold no run._", ""]
    a = fig.fixed_budget(curves, figures / "anytime_fixed_budget.png")
    b = fig.ecdf_targets(curves, figures / "anytime_ecdf.png")
    return [
        *md,
        "Each run of a frame is one IOHprofiler run (function = sequence, dimension = DOF, "
        "instance = frame); load the logs in IOHanalyzer for every other view.",
        "",
        f"![Fixed budget](figures/{a.name})",
        "",
        f"![ECDF of error targets](figures/{b.name})",
        "",
    ]


def _failed_section(inp: _Inputs) -> list[str]:
    """The runs that raised, with the exception line of their traceback."""
    md = ["## Failed runs", ""]
    if inp.failed.empty:
        return [*md, "None.", ""]
    return [
        *md,
        f"{len(inp.failed)} run(s) raised; they are left out of every statistic above. Error: "
        "the exception line of the recorded traceback.",
        "",
        markdown_table(
            inp.failed[["run_id", "algorithm", "layout", "budget", "sequence", "seed", "error"]]
        ),
    ]


def _hold_cells(frames: pd.DataFrame, refs: pd.DataFrame) -> pd.DataFrame:
    """ "mean / median" hold error per (layout, sequence) over the frames the runs tracked."""
    h = _tracked_references(frames, refs)
    g = h.groupby(["layout", "sequence"])["hold_error_mm"].agg(["mean", "median"]).reset_index()
    g["hold (no tracking)"] = (
        g["mean"].map("{:.1f}".format) + " / " + g["median"].map("{:.1f}".format)
    )
    return g[["layout", "sequence", "hold (no tracking)"]]


def _concat(parts: list[pd.DataFrame]) -> pd.DataFrame:
    parts = [p for p in parts if not p.empty]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
