"""Anytime logs in IOHprofiler's format: best-so-far, the files, reading them back with an
independent reader (iohinspector), and the report's anytime figures."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs
from hypothesis.extra import numpy as hnp

from mocap_gym.bench.anytime import AnytimeRun, FrameTrace, best_so_far, read_ioh, write_ioh
from mocap_gym.bench.report import write_report

from mocap_gym_bench_synthetic import synthetic_results


@given(
    hnp.arrays(np.float64, hs.integers(1, 60), elements=hs.floats(0, 10, width=32)),
    hs.integers(0, 2**31),
)
@settings(max_examples=80, deadline=None)
def test_best_so_far_is_the_running_minimum_and_its_pose(fit: np.ndarray, seed: int) -> None:
    err = np.random.default_rng(seed).uniform(0, 300, fit.size)
    best, at_best = best_so_far(fit, err)
    for i in range(fit.size):  # by hand: the first evaluation that reached the minimum so far
        j = int(np.argmin(fit[: i + 1]))  # argmin returns the first of ties
        assert best[i] == fit[j] and at_best[i] == err[j]


def _runs(rng: np.random.Generator, budget: int = 40) -> list[AnytimeRun]:
    """Two algorithms (one converging faster), two sequences, two layouts, two seeds, three
    frames; errors fall as the fitness does."""
    runs = []
    for alg, speed in (("fast", 0.2), ("slow", 0.05)):
        for seq in ("S1_walking", "S2_boxing"):
            for layout in ("28", "39"):
                for seed in (0, 1):
                    traces = []
                    for frame in (0, 1, 2):
                        n = budget - frame  # frames may spend fewer evaluations
                        fit = np.exp(-speed * np.arange(n)) + rng.uniform(0, 0.3, n)
                        err = 200.0 * fit + rng.uniform(0, 5, n)
                        err[rng.integers(n)] = np.nan if frame == 2 else err[0]
                        traces.append(FrameTrace(frame, fit, err))
                    runs.append(AnytimeRun(alg, layout, budget, seq, seed, tuple(traces)))
    return runs


def test_written_logs_read_back_by_our_reader(tmp_path: Path) -> None:
    runs = _runs(np.random.default_rng(0))
    root = write_ioh(runs, tmp_path / "logs")
    back = read_ioh(root)
    assert set(back["algorithm"]) == {"fast b40 paper", "slow b40 paper"}
    assert len(back.groupby(["algorithm", "sequence", "dimension", "run"])) == 2 * 2 * 2 * 2 * 3
    r = runs[5]  # fast, S2_boxing, 28 DOF, seed 1
    t = r.traces[1]
    best, err = best_so_far(t.fitness, t.error_mm)
    mine = back[
        (back["algorithm"] == r.label)
        & (back["sequence"] == r.sequence)
        & (back["dimension"] == int(r.layout))
        & (back["seed"] == r.seed)
        & (back["instance"] == t.frame)
    ]
    e = mine["evaluations"].to_numpy()
    assert e[0] == 1 and e[-1] == t.fitness.size
    np.testing.assert_allclose(mine["best_fitness"], best[e - 1], rtol=1e-9)
    np.testing.assert_allclose(mine["error_mm"], err[e - 1], rtol=1e-9)
    # rows between two logged evaluations hold the same best: the step function is lossless
    assert set(np.flatnonzero(np.diff(best) < 0) + 2) <= set(e)
    meta = json.loads(next((root / "fast_b40_paper").glob("*S2_boxing.json")).read_text())
    assert meta["function_name"] == "S2_boxing" and meta["maximization"] is False
    assert [s["dimension"] for s in meta["scenarios"]] == [28, 39]


def test_written_logs_read_back_by_iohinspector(tmp_path: Path) -> None:
    """IOHanalyzer's reader loads our logs. iohinspector is part of the ``test`` extra; CI
    (``CI=true``) must have it, elsewhere the test says how to get it."""
    if os.environ.get("CI"):
        import iohinspector
    else:
        iohinspector = pytest.importorskip(
            "iohinspector", reason='pip install -e ".[test]" installs it'
        )
    runs = _runs(np.random.default_rng(1))
    root = write_ioh(runs, tmp_path / "logs")
    dm = iohinspector.DataManager()
    dm.add_folder(str(root))
    over = dm.overview.to_pandas()
    assert len(over) == len(runs) * 3  # one IOHprofiler run per (run, frame)
    assert set(over["algorithm_name"]) == {"fast b40 paper", "slow b40 paper"}
    assert set(over["function_name"]) == {"S1_walking", "S2_boxing"}
    assert set(over["dimension"]) == {28, 39} and set(over["instance"]) == {0, 1, 2}
    data = dm.load(monotonic=False, include_meta_data=True).to_pandas()
    ours = read_ioh(root)
    assert len(data) == len(ours)
    # its monotonic view keeps the improvements: every row but a last one that repeats the best
    steps = dm.load(monotonic=True).to_pandas()
    repeat = ours.groupby(["algorithm", "sequence", "dimension", "run"])["best_fitness"].apply(
        lambda b: len(b) > 1 and b.iloc[-1] == b.iloc[-2]
    )
    assert len(steps) == len(ours) - int(repeat.sum())
    key = ["algorithm_name", "function_name", "dimension", "instance", "evaluations"]
    got = data.sort_values(key)["raw_y"].to_numpy()
    ours = ours.rename(columns={"algorithm": "algorithm_name", "sequence": "function_name"})
    np.testing.assert_allclose(got, ours.sort_values(key)["best_fitness"].to_numpy())
    assert np.isnan(data["error_mm"]).any()  # frames without ground truth survive the reader
    # the best of each run as IOHanalyzer reports it = the minimum fitness of the frame
    lows = sorted(float(t.fitness.min()) for r in runs for t in r.traces)
    np.testing.assert_allclose(sorted(over["best_y"]), lows)


def test_bad_traces_and_folders_are_refused(tmp_path: Path) -> None:
    ok = FrameTrace(0, np.ones(3), np.zeros(3))
    with pytest.raises(ValueError, match="one value per evaluation"):
        FrameTrace(0, np.ones(3), np.zeros(2))
    with pytest.raises(ValueError, match="fitness must be finite"):
        FrameTrace(0, np.array([1.0, np.nan]), np.zeros(2))
    with pytest.raises(ValueError, match="error_mm must be >= 0"):
        FrameTrace(0, np.ones(2), np.array([1.0, -1.0]))
    with pytest.raises(ValueError, match="real numbers"):
        FrameTrace(0, np.array([True, False]), np.zeros(2))
    with pytest.raises(ValueError, match="more evaluations than the budget"):
        AnytimeRun("x", "39", 2, "s", 0, (ok,))
    with pytest.raises(ValueError, match="a frame appears twice"):
        AnytimeRun("x", "39", 5, "s", 0, (ok, ok))
    with pytest.raises(ValueError, match="layout"):
        AnytimeRun("x", "DOF39", 5, "s", 0, (ok,))
    run = AnytimeRun("x", "39", 5, "s", 0, (ok,))
    with pytest.raises(ValueError, match="share"):
        write_ioh([run, run], tmp_path / "a")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me", encoding="utf-8")
    with pytest.raises(ValueError, match="not empty"):
        write_ioh([run], tmp_path / "mine")
    assert (tmp_path / "mine" / "notes.txt").is_file()
    write_ioh([run], tmp_path / "b")
    write_ioh([run], tmp_path / "b")  # rewriting its own logs is fine
    with pytest.raises(ValueError, match="no IOHprofiler logs"):
        read_ioh(tmp_path / "mine")


def test_report_draws_the_anytime_figures(tmp_path: Path) -> None:
    curves = read_ioh(write_ioh(_runs(np.random.default_rng(2)), tmp_path / "logs"))
    df = synthetic_results(algorithms={"x": 1.0}, layouts=("28",), budgets=(500,), n_failed=0)
    md = write_report(df, tmp_path / "rep", anytime=curves).read_text(encoding="utf-8")
    assert "### Anytime behaviour within a frame" in md
    for name in ("anytime_fixed_budget.png", "anytime_ecdf.png"):
        assert f"(figures/{name})" in md
        assert (tmp_path / "rep" / "figures" / name).stat().st_size > 10_000
    plain = write_report(df, tmp_path / "plain").read_text(encoding="utf-8")
    assert "Anytime" not in plain


def test_cli_report_picks_up_the_anytime_folder(tmp_path: Path, capsys) -> None:
    from mocap_gym.bench.__main__ import main as bench_main

    from mocap_gym_bench_synthetic import results_folder as _folder

    df = synthetic_results(algorithms={"x": 1.0, "y": 2.0}, layouts=("28",), budgets=(500,),
                           sequences=("S1_walking",), seeds=(0, 1), n_frames=3, n_failed=0)  # fmt: skip
    out = _folder(tmp_path, df)
    write_ioh(_runs(np.random.default_rng(3)), out / "anytime")
    assert bench_main(["report", str(out), "--no-references"]) == 0
    md = (out / "report" / "report.md").read_text(encoding="utf-8")
    assert "(figures/anytime_ecdf.png)" in md
    (out / "anytime" / "fast_b40_paper" / "IOHprofiler_f1_S1_walking.json").write_text("{")
    assert bench_main(["report", str(out), "--no-references"]) == 0
    assert "warning: anytime figures left out:" in capsys.readouterr().err
