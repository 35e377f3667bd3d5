"""The paper's findings across tracking protocols: findings_by_protocol and its report table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mocap_gym.bench import schema
from mocap_gym.bench.aggregate import treatment_labels
from mocap_gym.bench.findings import (
    FINDINGS,
    evaluate_findings,
    findings_by_protocol,
    paper_pairs,
    verdict_flips,
    wilcoxon_pairs,
)
from mocap_gym.bench.nonparametric import holm_adjust
from mocap_gym.bench.report import write_report

from mocap_gym_bench_synthetic import SYNTHETIC_MEANS, synthetic_results


def two_protocols() -> pd.DataFrame:
    """Under "paper" the paper's ordering; under "fair" hierarchical is planted worse than
    holistic for every EA (finding iii reversed), the rest unchanged."""
    kw = dict(budgets=(500,), sequences=("S1_walking", "S2_boxing"), n_failed=0)
    paper = synthetic_results(**kw).assign(protocol="paper")
    reversed_means = dict(SYNTHETIC_MEANS)
    for ea in ("cmaes", "de", "pso"):
        reversed_means[f"h-{ea}"] = reversed_means[ea] + 6.0
    reversed_means["psapf"] = 130.0  # keeps finding (i): every EA still beats its PF
    fair = synthetic_results(algorithms=reversed_means, rng_seed=1, **kw)
    fair = fair.assign(protocol="fair", run_id=fair["run_id"] + "-fair")
    return pd.concat([paper, fair], ignore_index=True)


@pytest.fixture(scope="module")
def by_protocol() -> tuple[pd.DataFrame, pd.DataFrame]:
    return findings_by_protocol(two_protocols())


def test_a_finding_holds_in_one_protocol_and_is_contradicted_in_the_other(by_protocol) -> None:
    table, pairs = by_protocol
    v = table.set_index(["finding", "protocol"])["verdict"]
    assert v["hierarchical_beats_holistic", "paper"] == "holds"
    assert v["hierarchical_beats_holistic", "fair"] == "contradicted"
    assert v["ea_beats_pf", "paper"] == v["ea_beats_pf", "fair"] == "holds"
    assert v["dof39_beats_dof28", "paper"] == v["dof39_beats_dof28", "fair"] == "holds"
    assert list(table["finding"].drop_duplicates()) == list(FINDINGS)
    # the median difference has the planted sign: h-x − x < 0 under paper, > 0 under fair
    m = table.set_index(["finding", "protocol"])["median_diff_mm"]
    assert m["hierarchical_beats_holistic", "paper"] < -5.0
    assert m["hierarchical_beats_holistic", "fair"] > 3.0


def test_each_protocol_is_tested_on_its_own_runs(by_protocol) -> None:
    table, pairs = by_protocol
    df = two_protocols()
    for protocol in ("paper", "fair"):
        alone = df[df["protocol"] == protocol].drop(columns="protocol")
        w = wilcoxon_pairs(alone, paper_pairs(alone["algorithm"].unique()))
        mine = pairs[pairs["protocol"] == protocol].reset_index(drop=True)
        np.testing.assert_allclose(mine["p_value"], w["p_value"])
        np.testing.assert_allclose(mine["median_diff_mm"], w["median_diff_mm"])
        ev = evaluate_findings(w).set_index("finding")
        got = table[table["protocol"] == protocol].set_index("finding")
        assert (got["verdict"] == ev["verdict"]).all()
        np.testing.assert_allclose(got["max_p_holm"], ev["max_p_holm"])
        # p_holm per pair is Holm within the finding
        for key in FINDINGS:
            sub = mine[mine["finding"] == key]
            np.testing.assert_allclose(sub["p_holm"], holm_adjust(sub["p_value"].to_numpy()))


def test_results_without_protocol_are_one_protocol_named_paper() -> None:
    df = synthetic_results(budgets=(500,), sequences=("S1_walking",), n_failed=0)
    table, _ = findings_by_protocol(df)
    assert set(table["protocol"]) == {"paper"} and len(table) == 3
    assert schema.protocols(df) == ["paper"]
    assert set(treatment_labels(df)) == set(SYNTHETIC_MEANS)


def test_by_protocol_splits_rows_without_a_protocol_into_the_default() -> None:
    df = synthetic_results(budgets=(500,), sequences=("S1_walking",), n_failed=0)
    assert [name for name, _ in schema.by_protocol(df)] == ["paper"]
    runs = df["run_id"].unique()
    mixed = df.assign(protocol=np.where(df["run_id"].isin(runs[::2]), "fair", None))
    parts = dict(schema.by_protocol(mixed))
    assert list(parts) == schema.protocols(mixed) == ["fair", "paper"]
    assert sum(len(p) for p in parts.values()) == len(mixed)
    assert (parts["paper"]["protocol"] == "paper").all()  # the NaN rows, named
    table, _ = findings_by_protocol(mixed)
    assert set(table["protocol"]) == {"fair", "paper"}
    assert schema.by_protocol(df.iloc[:0]) == []


def test_report_adds_the_finding_by_protocol_table(tmp_path: Path) -> None:
    md = write_report(two_protocols(), tmp_path).read_text(encoding="utf-8")
    assert "## Findings across tracking protocols" in md
    assert "| finding | fair | paper |" in md
    (row,) = [ln for ln in md.splitlines() if ln.startswith("| hierarchical beats holistic")]
    fair, paper = row.split(" | ")[1:3]
    assert fair.startswith("contradicted (Holm p ≤ ") and " mm)" in fair
    assert paper.startswith("holds (Holm p ≤ ")
    # the protocols are stated once, in the first lines, not again under Data
    first = md.split("## Data")[0]
    assert "**Tracking protocol `fair`**" in first and "**Tracking protocol `paper`**" in first
    assert md.count("**Tracking protocol `fair`**") == 1
    assert "tracking protocols:" not in md
    assert "| h-cmaes@fair |" in md or "h-cmaes@fair" in md  # labels carry the protocol
    wil = pd.read_csv(tmp_path / "tables" / "wilcoxon.csv")
    assert set(wil["protocol"]) == {"fair", "paper"}
    assert len(pd.read_csv(tmp_path / "tables" / "findings.csv")) == 6


def test_one_protocol_column_leaves_the_report_as_it_was(tmp_path: Path) -> None:
    df = synthetic_results(budgets=(500,), sequences=("S1_walking",), n_failed=1)
    old = write_report(df, tmp_path / "old").read_text(encoding="utf-8")
    new = write_report(df.assign(protocol="paper"), tmp_path / "new").read_text(encoding="utf-8")
    assert new == old  # results without the column were measured under the paper's protocol
    assert new.count("**Tracking protocol `paper`**") == 1


# ------------------------------------------------------------- protocols against the baseline
def test_protocol_comparison_finds_a_planted_aid_and_pairs_runs() -> None:
    """An aid planted 20 mm better for h-cmaes only, 0 for apf: the table calls h-cmaes better
    (Holm-adjusted), apf not significant, pairs the same runs, and pools an ``all`` row."""
    from mocap_gym.bench.protocol_compare import protocol_comparison

    kw = dict(algorithms={"apf": 120.0, "h-cmaes": 80.0}, layouts=("39",), budgets=(500,),
              sequences=("S1_walking", "S2_boxing", "S3_gesturing"), n_failed=0, noise_mm=1.0)  # fmt: skip
    fair = synthetic_results(**kw).assign(protocol="fair")
    aided = fair.copy()
    aided["error_mm"] = aided["error_mm"] - np.where(aided["algorithm"] == "h-cmaes", 20.0, 0.0)
    aided["error_mm"] += np.random.default_rng(3).normal(0, 0.5, len(aided))
    aided = aided.assign(protocol="aided", run_id=aided["run_id"] + "-aided")
    t = protocol_comparison(pd.concat([aided, fair], ignore_index=True))
    assert t.attrs["baseline"] == "fair" and set(t["protocol"]) == {"aided"}
    row = t.set_index("algorithm")
    assert list(row.index) == ["apf", "h-cmaes", "all"]
    assert row.loc["h-cmaes", "verdict"] == "better" and row.loc["h-cmaes", "n_pairs"] == 15
    assert row.loc["h-cmaes", "mean_diff_mm"] == pytest.approx(-20.0, abs=0.5)
    assert row.loc["apf", "verdict"] == "not significant"
    assert row.loc["all", "n_pairs"] == 30
    assert (t["p_holm"] >= t["p"]).all()
    with pytest.raises(ValueError, match="baseline protocol 'paper' is not in the results"):
        protocol_comparison(fair.assign(protocol="x").pipe(lambda d: pd.concat([d, fair])),
                            baseline="paper")  # fmt: skip
    assert protocol_comparison(fair).empty  # one protocol: nothing to compare


def test_report_has_the_protocols_against_the_baseline_section(tmp_path: Path) -> None:
    md = write_report(two_protocols(), tmp_path).read_text(encoding="utf-8")
    assert "## Protocols against the baseline" in md and "Baseline: `fair`" in md
    t = pd.read_csv(tmp_path / "tables" / "protocols.csv")
    assert set(t["protocol"]) == {"paper"} and "all" in set(t["algorithm"])


# ------------------------------------------------------------- which choices flip a verdict
def test_verdict_flips_name_the_protocol_choices_that_differ(by_protocol) -> None:
    from mocap_gym.problem import PROTOCOLS

    table, _ = by_protocol
    flips = verdict_flips(table)
    assert flips[
        ["finding", "protocol_a", "verdict_a", "protocol_b", "verdict_b"]
    ].values.tolist() == [["hierarchical_beats_holistic", "fair", "contradicted", "paper", "holds"]]
    choices = flips["choices"].iloc[0].split("; ")
    assert "elitism: 'all' → 'hierarchical'" in choices
    assert "elitism_cost: 'budget' → 'free'" in choices
    assert "rules.cmaes.spread: 0.1 → 1.0" in choices  # fair's default rule, paper's CMA-ES one
    assert not any(c.startswith(("name", "description")) for c in choices)
    assert flips["n_choices"].iloc[0] == len(choices)
    # a protocol whose content is unknown here, and a table where nothing flips
    custom = verdict_flips(table, {"paper": PROTOCOLS["paper"]})  # "fair" unknown
    assert custom["n_choices"].tolist() == [-1]
    same = table[table["finding"] != "hierarchical_beats_holistic"]
    assert verdict_flips(same).empty


def test_report_lists_the_flipping_choices(tmp_path: Path) -> None:
    md = write_report(two_protocols(), tmp_path).read_text(encoding="utf-8")
    assert "### Protocol choices that flip a verdict" in md
    (row,) = [ln for ln in md.splitlines() if "fair: contradicted → paper: holds" in ln]
    assert "| hierarchical beats holistic" in row and "elitism: 'all' → 'hierarchical'" in row
    flips = pd.read_csv(tmp_path / "tables" / "verdict_flips.csv")
    assert len(flips) == 1 and flips["n_choices"].iloc[0] > 3
