"""Tests of the bench statistics (schema, aggregate, nonparametric, findings): against scipy and hand-computed values, planted effects,
degenerate input."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from mocap_gym.bench import schema
from mocap_gym.bench.aggregate import problem_table, run_summary, summary_table, treatment_labels
from mocap_gym.bench.findings import FINDINGS, Pair, evaluate_findings, paper_pairs, wilcoxon_pairs
from mocap_gym.bench.nonparametric import (
    friedman_iman_davenport,
    holm_adjust,
    holm_vs_control,
    wilcoxon_signed_rank,
)

from mocap_gym_bench_synthetic import SYNTHETIC_MEANS, synthetic_results

# ---------------------------------------------------------------------------------------------
# Friedman / Iman–Davenport
# ---------------------------------------------------------------------------------------------
# 3 problems x 3 algorithms. Ranks per row: [1,2,3], [1,3,2], [1,2,3] -> rank sums [3, 7, 8].
# chi2 = 12 / (n k (k+1)) * sum(R_j^2) - 3 n (k+1) = 12/36 * 122 - 36 = 14/3
# F = (n-1) chi2 / (n(k-1) - chi2) = 2 * 14/3 / (6 - 14/3) = 7, dof (2, 4).
HAND = pd.DataFrame(
    [[10.0, 20.0, 30.0], [11.0, 31.0, 21.0], [12.0, 22.0, 32.0]], columns=["a", "b", "c"]
)


def test_friedman_hand_example() -> None:
    fr = friedman_iman_davenport(HAND)
    assert fr.algorithms == ("a", "b", "c")
    np.testing.assert_allclose(fr.average_ranks.to_numpy(), [1.0, 7 / 3, 8 / 3])
    assert fr.chi2 == pytest.approx(14 / 3)
    assert fr.f_statistic == pytest.approx(7.0)
    assert (fr.df1, fr.df2) == (2, 4)
    assert fr.f_p == pytest.approx(sps.f.sf(7.0, 2, 4))
    assert fr.chi2_p == pytest.approx(sps.chi2.sf(14 / 3, 2))
    assert fr.best == "a"


@pytest.mark.parametrize("ties", [False, True])
def test_friedman_matches_scipy(ties: bool) -> None:
    rng = np.random.default_rng(3)
    table = rng.normal(size=(12, 5)) + np.arange(5) * 0.4
    if ties:
        table = np.round(table)  # many ties within rows
    fr = friedman_iman_davenport(table)
    ref = sps.friedmanchisquare(*table.T)
    assert fr.chi2 == pytest.approx(ref.statistic, rel=1e-12)
    assert fr.chi2_p == pytest.approx(ref.pvalue, rel=1e-9)
    n, k = table.shape
    f = (n - 1) * ref.statistic / (n * (k - 1) - ref.statistic)
    assert fr.f_statistic == pytest.approx(f)
    assert fr.f_p == pytest.approx(sps.f.sf(f, k - 1, (k - 1) * (n - 1)))
    np.testing.assert_allclose(
        fr.average_ranks.to_numpy(), sps.rankdata(table, axis=1).mean(axis=0)
    )
    assert fr.algorithms == ("0", "1", "2", "3", "4")


def test_friedman_perfect_agreement_and_all_ties() -> None:
    perfect = np.tile([1.0, 2.0, 3.0], (4, 1)) + np.arange(4)[:, None]
    fr = friedman_iman_davenport(perfect)
    assert fr.chi2 == pytest.approx(4 * 2)  # chi2 reaches its maximum n(k-1)
    assert fr.f_statistic == np.inf
    assert fr.f_p == 0.0
    tied = friedman_iman_davenport(np.full((5, 3), 7.0))
    assert tied.all_tied
    assert (tied.chi2, tied.chi2_p, tied.f_statistic, tied.f_p) == (0.0, 1.0, 0.0, 1.0)


@pytest.mark.parametrize(
    ("table", "match"),
    [
        (np.ones((5, 1)), "at least 2 algorithms"),
        (np.array([[1.0, 2.0, 3.0]]), "at least 2 problems"),
        (np.array([[1.0, np.nan], [2.0, 3.0]]), "NaN"),
        (np.ones(4), "2-D"),
    ],
)
def test_friedman_degenerate_inputs_raise(table: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        friedman_iman_davenport(table)


# ---------------------------------------------------------------------------------------------
# Holm
# ---------------------------------------------------------------------------------------------
def test_holm_adjust_hand_example() -> None:
    # sorted 0.01, 0.03, 0.04 -> 3*0.01, max(0.03, 2*0.03), max(0.06, 1*0.04)
    np.testing.assert_allclose(holm_adjust([0.01, 0.04, 0.03]), [0.03, 0.06, 0.06])
    np.testing.assert_allclose(holm_adjust([0.5, 0.6]), [1.0, 1.0])
    np.testing.assert_allclose(holm_adjust([0.2]), [0.2])
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        holm_adjust([0.1, np.nan])


def test_holm_adjust_agrees_with_step_down_rejections() -> None:
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 0.1, size=8)
    alpha = 0.05
    # Holm's procedure: reject sorted H_(i) while p_(i) <= alpha / (m - i + 1).
    order = np.argsort(p)
    rejected = np.zeros(p.size, bool)
    for i, j in enumerate(order):
        if p[j] > alpha / (p.size - i):
            break
        rejected[j] = True
    np.testing.assert_array_equal(holm_adjust(p) <= alpha, rejected)


def test_holm_vs_control_hand_example() -> None:
    res = holm_vs_control(HAND)
    assert res.control == "a"
    se = np.sqrt(3 * 4 / (6 * 3))
    assert res.se == pytest.approx(se)
    t = res.table.set_index("algorithm")
    z_b, z_c = (7 / 3 - 1) / se, (8 / 3 - 1) / se
    assert t.loc["b", "z"] == pytest.approx(z_b)
    assert t.loc["c", "z"] == pytest.approx(z_c)
    p_b, p_c = 2 * sps.norm.sf(z_b), 2 * sps.norm.sf(z_c)
    assert t.loc["c", "p_holm"] == pytest.approx(2 * p_c)  # smallest p: times m = 2
    assert t.loc["b", "p_holm"] == pytest.approx(max(2 * p_c, p_b))
    assert list(res.table["algorithm"]) == ["c", "b"]  # sorted by p
    assert set(t["better"]) == {"a"}


def test_holm_explicit_control_and_errors() -> None:
    res = holm_vs_control(HAND, control="c")
    t = res.table.set_index("algorithm")
    assert t.loc["a", "z"] < 0
    assert t.loc["a", "better"] == "a"
    with pytest.raises(ValueError, match="not one of"):
        holm_vs_control(HAND, control="zzz")
    with pytest.raises(ValueError, match="alpha"):
        holm_vs_control(HAND, alpha=1.5)


# ---------------------------------------------------------------------------------------------
# Aggregation
# ---------------------------------------------------------------------------------------------
def _tiny() -> pd.DataFrame:
    rows = []
    for alg, errs in {"a": [1.0, np.nan, 3.0], "b": [5.0, 7.0, 9.0]}.items():
        for f, e in enumerate(errs):
            rows.append(
                dict(
                    algorithm=alg,
                    options="{}",
                    layout="28",
                    budget=500,
                    sequence="S1_walking",
                    seed=0,
                    frame=f,
                    error_mm=e,
                    fitness=0.1,
                    evaluations=500,
                    wall_s=0.5,
                    run_id=f"{alg}-0",
                    status="ok",
                )
            )
    rows.append(
        dict(
            algorithm="c",
            options="{}",
            layout="28",
            budget=500,
            sequence="S1_walking",
            seed=0,
            frame=-1,
            error_mm=np.nan,
            fitness=np.nan,
            evaluations=0,
            wall_s=np.nan,
            run_id="c-0",
            status="failed",
            traceback="Traceback (most recent call last):\n  File x\nValueError: boom",
        )
    )
    return pd.DataFrame(rows)


def test_run_summary_ignores_nan_frames_and_failed_runs() -> None:
    runs = run_summary(_tiny()).set_index("algorithm")
    assert list(runs.index) == ["a", "b"]
    assert runs.loc["a", "error_mm"] == pytest.approx(2.0)
    assert runs.loc["a", "n_frames"] == 3
    assert runs.loc["a", "n_valid_frames"] == 2
    assert runs.loc["b", "median_error_mm"] == pytest.approx(7.0)
    assert runs.loc["b", "wall_s"] == pytest.approx(0.5)


def test_failed_runs_extracts_exception_line() -> None:
    failed = schema.failed_runs(_tiny())
    assert list(failed["run_id"]) == ["c-0"]
    assert failed.loc[0, "error"] == "ValueError: boom"
    assert schema.failed_runs(_tiny().query("status == 'ok'")).empty


def test_summary_table_matches_direct_computation() -> None:
    df = synthetic_results(algorithms={"x": 50.0, "y": 60.0}, n_failed=0)
    summ = summary_table(df)
    assert len(summ) == 2 * 2 * 2 * 2  # treatment x layout x budget x sequence
    cell = summ.query("treatment == 'y' and layout == '39' and budget == 1500")
    cell = cell[cell["sequence"] == "S2_boxing"].iloc[0]
    raw = df.query("algorithm == 'y' and layout == '39' and budget == 1500")
    raw = raw[raw["sequence"] == "S2_boxing"]["error_mm"]
    assert cell["mean_error_mm"] == pytest.approx(raw.mean())
    assert cell["median_error_mm"] == pytest.approx(raw.median())
    assert cell["n_runs"] == 5
    assert cell["n_frames"] == raw.notna().sum()


def test_treatment_labels_split_distinct_options() -> None:
    df = _tiny().query("status == 'ok'").copy()
    df.loc[(df["algorithm"] == "b") & (df["frame"] == 0), "options"] = json.dumps({"F": 0.5})
    labels = treatment_labels(df)
    assert set(labels[df["algorithm"] == "a"]) == {"a"}
    assert set(labels[df["algorithm"] == "b"]) == {"b[{}]", 'b[{"F": 0.5}]'}


def test_validate_results_errors() -> None:
    with pytest.raises(ValueError, match="missing columns"):
        schema.validate_results(_tiny().drop(columns=["error_mm"]))
    bad = _tiny()
    bad.loc[0, "status"] = "done"
    with pytest.raises(ValueError, match="'ok' or 'failed'"):
        schema.validate_results(bad)
    with pytest.raises(ValueError, match="DataFrame"):
        schema.validate_results([1, 2])  # type: ignore[arg-type]


def test_problem_table_drops_incomplete_and_refuses_duplicates() -> None:
    df = synthetic_results(algorithms={"x": 50.0, "y": 60.0}, n_failed=1)
    table, dropped = problem_table(run_summary(df))
    assert dropped == 1
    assert list(table.columns) == ["x", "y"]
    assert len(table) == 2 * 2 * 2 * 5 - 1
    runs = run_summary(df)
    with pytest.raises(ValueError, match="share the same"):
        problem_table(pd.concat([runs, runs.iloc[:1]]))


# ---------------------------------------------------------------------------------------------
# Wilcoxon pairs and the paper's pairs
# ---------------------------------------------------------------------------------------------
def test_paper_pairs_full_and_partial() -> None:
    all_algos = ["apf", "psapf", "cmaes", "h-cmaes", "de", "h-de", "pso", "h-pso"]
    pairs = paper_pairs(all_algos)
    by = {f: [p for p in pairs if p.finding == f] for f in FINDINGS}
    assert len(by["ea_beats_pf"]) == 6
    assert Pair("treatment", "h-de", "psapf", finding="ea_beats_pf") in pairs
    assert {(p.a, p.b) for p in by["hierarchical_beats_holistic"]} == {
        ("h-cmaes", "cmaes"),
        ("h-de", "de"),
        ("h-pso", "pso"),
    }
    assert len(by["dof39_beats_dof28"]) == 6
    layout_pairs = [p for p in pairs if p.factor == "layout"]
    assert len(layout_pairs) == 8  # every algorithm; the two PFs are informational
    assert {p.where for p in layout_pairs if p.finding is None} == {
        (("treatment", "apf"),),
        (("treatment", "psapf"),),
    }

    partial = paper_pairs(["pso", "apf", "mine"], layouts_present=["28", "39"])
    assert [p.name for p in partial] == [
        "pso vs apf",
        "apf: 39 vs 28 DOF",
        "pso: 39 vs 28 DOF",
        "mine: 39 vs 28 DOF",
    ]
    assert paper_pairs(["pso", "apf"], layouts_present=["39"]) == [
        Pair("treatment", "pso", "apf", finding="ea_beats_pf")
    ]
    assert paper_pairs(["h-pso"], layouts_present=["28"]) == []


def test_wilcoxon_matches_scipy_and_detects_planted_effect() -> None:
    df = synthetic_results(algorithms={"good": 90.0, "bad": 93.0}, noise_mm=6.0, n_failed=0)
    res = wilcoxon_pairs(df, [Pair("treatment", "good", "bad")]).iloc[0]
    runs = run_summary(df)
    piv = runs.pivot(index=list(schema.PROBLEM_KEYS), columns="treatment", values="error_mm")
    d = (piv["good"] - piv["bad"]).to_numpy()
    ref = sps.wilcoxon(d)
    assert res["n"] == 40 == d.size
    assert res["statistic"] == pytest.approx(ref.statistic)
    assert res["p_value"] == pytest.approx(ref.pvalue)
    assert res["r_plus"] + res["r_minus"] == pytest.approx(40 * 41 / 2)
    assert min(res["r_plus"], res["r_minus"]) == pytest.approx(ref.statistic)
    assert res["better"] == "good"
    assert res["r_plus"] > res["r_minus"]
    assert res["median_diff_mm"] == pytest.approx(np.median(d))
    assert res["median_diff_mm"] < 0
    assert res["significant"]
    # Swapping the members flips the direction, not the p-value.
    swapped = wilcoxon_pairs(df, [Pair("treatment", "bad", "good")]).iloc[0]
    assert swapped["better"] == "good"
    assert swapped["p_value"] == pytest.approx(res["p_value"])
    assert swapped["r_minus"] == pytest.approx(res["r_plus"])


def test_wilcoxon_layout_pair_pairs_layouts_within_algorithm() -> None:
    df = synthetic_results(algorithms={"x": 80.0, "y": 100.0}, n_failed=0)
    res = wilcoxon_pairs(df, paper_pairs(["x", "y"]))
    assert list(res["pair"]) == ["x: 39 vs 28 DOF", "y: 39 vs 28 DOF"]
    assert (res["n"] == 2 * 2 * 5).all()  # budget x sequence x seed
    assert (res["better"] == "39").all()
    assert (res["p_value"] < 1e-4).all()


def test_wilcoxon_degenerate_pairs() -> None:
    df = synthetic_results(algorithms={"x": 80.0, "y": 100.0}, n_failed=0)
    # identical copies -> all differences zero
    twin = df[df["algorithm"] == "x"].assign(algorithm="x2", run_id=lambda d: d["run_id"] + "-2")
    both = pd.concat([df, twin], ignore_index=True)
    res = wilcoxon_pairs(both, [Pair("treatment", "x", "x2"), Pair("treatment", "x", "absent")])
    tie, absent = res.iloc[0], res.iloc[1]
    assert (tie["better"], tie["p_value"], tie["note"]) == ("tie", 1.0, "all differences are zero")
    assert absent["n"] == 0
    assert np.isnan(absent["p_value"])
    assert "no problem" in absent["note"]
    with pytest.raises(ValueError, match="itself"):
        wilcoxon_pairs(df, [Pair("treatment", "x", "x")])


# ---------------------------------------------------------------------------------------------
# Findings
# ---------------------------------------------------------------------------------------------
def _findings(df: pd.DataFrame) -> pd.DataFrame:
    w = wilcoxon_pairs(df, paper_pairs(df["algorithm"].unique(), df["layout"].unique()))
    return evaluate_findings(w).set_index("finding")


def test_findings_hold_on_paper_like_data() -> None:
    f = _findings(synthetic_results())
    assert set(f["verdict"]) == {"holds"}
    assert f.loc["ea_beats_pf", "n_support"] == 6
    assert (f["max_p_holm"] < 0.05).all()


def test_findings_detect_reversed_effects() -> None:
    means = dict(SYNTHETIC_MEANS)
    means["h-pso"] = means["pso"] + 4.0  # worse than holistic pso, still beats psapf
    df = synthetic_results(algorithms=means, layout_effect_mm={"28": 0.0, "39": 10.0})
    f = _findings(df)
    assert f.loc["hierarchical_beats_holistic", "verdict"] == "contradicted"
    assert f.loc["hierarchical_beats_holistic", "n_support"] == 2
    assert f.loc["dof39_beats_dof28", "verdict"] == "contradicted"
    assert f.loc["ea_beats_pf", "verdict"] == "holds"


def test_findings_not_testable_without_pairs() -> None:
    df = synthetic_results(algorithms={"cmaes": 90.0}, layouts=("39",))
    f = _findings(df)
    assert set(f["verdict"]) == {"not testable"}
    assert (f["n_pairs"] == 0).all()


def test_wilcoxon_signed_rank_against_scipy_and_degenerate_input() -> None:
    rng = np.random.default_rng(5)
    x = rng.normal(size=30)
    y = x + rng.normal(0.3, 1.0, size=30)
    y[:3] = x[:3]  # three zero differences, discarded
    res = wilcoxon_signed_rank(x, y)
    ref = sps.wilcoxon((x - y)[3:])  # the test runs on the non-zero differences
    assert (res.n, res.n_nonzero) == (30, 27)
    assert res.p_value == pytest.approx(ref.pvalue)
    assert min(res.r_lower, res.r_higher) == pytest.approx(ref.statistic)
    assert res.r_lower + res.r_higher == pytest.approx(27 * 28 / 2)
    assert res.r_lower > res.r_higher  # x is mostly lower
    assert res.median_diff == pytest.approx(np.median(x - y))
    same = wilcoxon_signed_rank(x, x)
    assert (same.statistic, same.p_value, same.r_lower, same.r_higher) == (0.0, 1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="same length"):
        wilcoxon_signed_rank(x, y[:-1])
    with pytest.raises(ValueError, match="NaN"):
        wilcoxon_signed_rank(np.array([1.0, np.nan]), np.array([0.0, 0.0]))
