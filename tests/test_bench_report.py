"""Tests of mocap_gym.bench.report.write_report on synthetic results."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from mocap_gym.bench.findings import FINDINGS
from mocap_gym.bench.report import markdown_table, write_report

from mocap_gym_bench_synthetic import synthetic_results

SECTIONS = (
    "## Data",
    "## Findings",
    "## Mean and median error per algorithm × layout × budget × sequence",
    "## Friedman test with Iman–Davenport correction and Holm post-hoc",
    "## Wilcoxon signed-rank tests for the paper's pairs",
    "## Figures",
    "## Failed runs",
)


@pytest.fixture(scope="module")
def full_report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("report")
    path = write_report(synthetic_results(), out, title="Synthetic grid")
    return path, path.read_text(encoding="utf-8")


def _finding_line(md: str, key: str) -> str:
    desc = FINDINGS[key]
    (line,) = [ln for ln in md.splitlines() if ln.startswith(f"- **{desc}**")]
    return line


def test_report_files_and_sections(full_report: tuple[Path, str]) -> None:
    path, md = full_report
    assert path.name == "report.md"
    assert md.startswith("# Synthetic grid")
    positions = [md.index(s) for s in SECTIONS]
    assert positions == sorted(positions)
    for name in (
        "summary",
        "runs",
        "friedman",
        "average_ranks",
        "holm",
        "wilcoxon",
        "findings",
        "failed_runs",
    ):
        assert (path.parent / "tables" / f"{name}.csv").stat().st_size > 0
    summary = pd.read_csv(path.parent / "tables" / "summary.csv")
    assert len(summary) == 8 * 2 * 2 * 2
    # summary rows and Friedman blocks
    assert "| 39 | 1500 | S2_boxing |" in md
    assert "### All layouts and budgets" in md
    assert "### Layout 28, budget 500" in md
    assert "Iman–Davenport F(7, " in md
    assert "Holm post-hoc against the best-ranked **h-cmaes**" in md
    assert "| h-pso vs pso |" in md
    assert "| cmaes: 39 vs 28 DOF |" in md


def test_report_pngs_are_valid_images(full_report: tuple[Path, str]) -> None:
    path, md = full_report
    figs = sorted((path.parent / "figures").glob("*.png"))
    names = {f.name for f in figs}
    assert names == {
        "boxplot_budget500.png",
        "boxplot_budget1500.png",
        "error_along_sequence.png",
        "error_vs_budget.png",
        "error_vs_wall_time.png",
    }
    for f in figs:
        assert f.stat().st_size > 10_000
        with Image.open(f) as im:
            im.verify()
        with Image.open(f) as im:
            assert im.format == "PNG"
            assert min(im.size) > 200
            assert len(im.convert("L").getcolors(maxcolors=1 << 16) or []) > 10
        assert f"(figures/{f.name})" in md


def test_report_findings_and_failures(full_report: tuple[Path, str]) -> None:
    path, md = full_report
    for key in FINDINGS:
        assert "**holds**" in _finding_line(md, key)
    assert "6 of 6 pairs significantly support it" in _finding_line(md, "ea_beats_pf")
    # each verdict comes with its effect: the median over its pairs of the median difference
    found = pd.read_csv(path.parent / "tables" / "findings.csv").set_index("finding")
    wil = pd.read_csv(path.parent / "tables" / "wilcoxon.csv")
    for key in FINDINGS:
        effect = np.median(wil.loc[wil["finding"] == key, "median_diff_mm"])
        assert found.loc[key, "median_diff_mm"] == pytest.approx(effect) and effect < 0
        assert f"effect: median paired difference {effect:.1f} mm" in _finding_line(md, key)
    failed = md[md.index("## Failed runs") :]
    assert "apf-28-500-S1_walking-0" in failed
    assert "RuntimeError: synthetic failure of apf-28-500-S1_walking-0" in failed
    assert "1 incomplete problem(s) dropped" in md


def test_report_reflects_reversed_finding(tmp_path: Path) -> None:
    means = {"pso": 90.0, "h-pso": 105.0, "apf": 120.0, "psapf": 110.0}
    df = synthetic_results(algorithms=means, budgets=(500,), sequences=("S1_walking",))
    md = write_report(df, tmp_path).read_text(encoding="utf-8")
    assert "**contradicted**" in _finding_line(md, "hierarchical_beats_holistic")
    assert "h-pso vs pso (pso, p_holm=" in _finding_line(md, "hierarchical_beats_holistic")
    assert "**holds**" in _finding_line(md, "ea_beats_pf")
    # a single budget: no per-(layout, budget) blocks beyond one per layout, trade-off noted
    assert "Only one budget (500)" in md


def test_report_partial_grid_explains_skips(tmp_path: Path) -> None:
    df = synthetic_results(
        algorithms={"cmaes": 90.0, "apf": 110.0},
        layouts=("39",),
        budgets=(1500,),
        sequences=("S3_gesturing",),
        seeds=(7,),
        n_failed=0,
    )
    md = write_report(df, tmp_path).read_text(encoding="utf-8")
    assert "_Skipped: need at least 2 problems (rows) to rank algorithms across, got 1._" in md
    assert "needs layouts 28 and 39; present: 39" in _finding_line(md, "dof39_beats_dof28")
    assert "**not testable**" in _finding_line(md, "hierarchical_beats_holistic")
    ea = _finding_line(md, "ea_beats_pf")
    assert "**not significant**" in ea
    assert "only 1 non-zero differences" in md
    assert "None." in md[md.index("## Failed runs") :]
    assert (tmp_path / "figures" / "boxplot_budget1500.png").exists()


def test_report_single_algorithm_and_no_success(tmp_path: Path) -> None:
    one = synthetic_results(algorithms={"pso": 90.0}, layouts=("28",), n_failed=0)
    md = write_report(one, tmp_path / "one").read_text(encoding="utf-8")
    assert "_Skipped: need at least 2 algorithms (columns) to compare, got 1._" in md

    dead = synthetic_results(
        algorithms={"pso": 90.0},
        layouts=("28",),
        budgets=(500,),
        sequences=("S1_walking",),
        seeds=(0,),
        n_failed=1,
    )
    md = write_report(dead, tmp_path / "dead").read_text(encoding="utf-8")
    assert "No successful run: nothing to analyse." in md
    assert "pso-28-500-S1_walking-0" in md


def test_report_rejects_bad_input(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="missing columns"):
        write_report(pd.DataFrame({"algorithm": ["x"]}), tmp_path)
    with pytest.raises(ValueError, match="alpha"):
        write_report(synthetic_results(algorithms={"x": 1.0}), tmp_path, alpha=0.0)


def test_markdown_table_escapes_and_formats() -> None:
    md = markdown_table(pd.DataFrame({"a": ["x|y"], "p": [1.23456e-7], "ok": [True]}))
    assert md.splitlines() == ["| a | p | ok |", "|---|---|---|", "| x\\|y | 1.235e-07 | yes |"]
    assert markdown_table(pd.DataFrame()) == "_(empty)_\n"
