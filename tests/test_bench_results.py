"""Bad results and bad command lines: the results-table validation (property tests), results
folders with damaged, foreign or duplicated run files, and the bench CLI's errors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hs

from mocap_gym.bench import results_folder as rf
from mocap_gym.bench import schema
from mocap_gym.bench.__main__ import main as bench_main
from mocap_gym.bench.run_spec import FORMAT_VERSION

from mocap_gym_bench_synthetic import results_folder as _folder
from mocap_gym_bench_synthetic import synthetic_results


# ---------------------------------------------------------------------------------------------
# The results table: property tests
# ---------------------------------------------------------------------------------------------
@hs.composite
def results_tables(draw: hs.DrawFn) -> pd.DataFrame:
    """A valid results table: 1-3 runs of 1-4 frames, maybe one failed run, NaN errors."""
    rows = []
    n_runs = draw(hs.integers(1, 3))
    for r in range(n_runs):
        base = dict(
            algorithm=draw(hs.sampled_from(["apf", "cmaes", "ng:PSO"])),
            options="{}",
            layout=draw(hs.sampled_from(["28", "39"])),
            budget=draw(hs.integers(1, 5000)),
            sequence="S1_walking",
            seed=r,  # distinct coordinates per run
            run_id=f"run{r}",
        )
        if draw(hs.booleans()) and r == 0:
            rows.append(
                dict(base, frame=-1, error_mm=np.nan, fitness=np.nan, evaluations=0,
                     wall_s=draw(hs.floats(0, 10)), status="failed", traceback="Boom: x")
            )  # fmt: skip
            continue
        for f in range(draw(hs.integers(1, 4))):
            err = draw(hs.one_of(hs.just(np.nan), hs.floats(0, 1e4)))
            rows.append(
                dict(base, frame=f, error_mm=err, fitness=draw(hs.floats(-1e3, 1e3)),
                     evaluations=draw(hs.integers(0, 5000)), wall_s=draw(hs.floats(0, 1e3)),
                     status="ok", traceback="")
            )  # fmt: skip
    return pd.DataFrame(rows)


@given(results_tables())
@settings(max_examples=60, deadline=None)
def test_valid_tables_pass_and_normalising_is_idempotent(df: pd.DataFrame) -> None:
    assert schema.results_problems(df) == []
    once = schema.validate_results(df)
    pd.testing.assert_frame_equal(schema.validate_results(once), once)
    assert once["budget"].dtype == np.int64 and once["error_mm"].dtype == np.float64
    assert len(schema.ok_frames(df)) == int(((df["status"] == "ok") & (df["frame"] >= 0)).sum())


# (column, impossible value, where: "ok" rows or "any" row, words of the message)
_BREAKS = [
    ("error_mm", -0.5, "any", "'error_mm' must be >= 0"),
    ("error_mm", np.inf, "any", "'error_mm' must be finite or NaN"),
    ("fitness", np.nan, "ok", "'fitness' must be finite on ok rows"),
    ("fitness", -np.inf, "ok", "'fitness' must be finite on ok rows"),
    ("wall_s", -1.0, "any", "'wall_s' must be >= 0"),
    ("wall_s", np.nan, "ok", "'wall_s' must be finite on ok rows"),
    ("evaluations", 2.5, "any", "'evaluations' must be a whole number"),
    ("evaluations", -3, "any", "'evaluations' must be a whole number"),
    ("budget", 0, "any", "'budget' must be >= 1"),
    ("budget", 2.5, "any", "'budget' must hold integers"),
    ("seed", -1, "any", "'seed' must be >= 0"),
    ("frame", -1, "ok", "'frame' must be >= 0 on ok rows"),
    ("frame", np.nan, "any", "'frame' must hold integers"),
    ("status", "done", "any", "'status' must be 'ok' or 'failed'"),
    ("error_mm", "far", "any", "'error_mm' must hold real numbers"),
    ("run_id", None, "any", "'run_id' must hold text"),
]


@given(results_tables(), hs.sampled_from(_BREAKS), hs.integers(0, 1000))
@settings(max_examples=120, deadline=None)
def test_one_impossible_value_is_named(df: pd.DataFrame, brk: tuple, pick: int) -> None:
    col, value, where, words = brk
    rows = (
        np.flatnonzero((df["status"] == "ok").to_numpy()) if where == "ok" else np.arange(len(df))
    )
    if rows.size == 0:
        return
    df = df.astype({col: object})
    df.iloc[rows[pick % rows.size], df.columns.get_loc(col)] = value
    problems = schema.results_problems(df)
    assert any(words in p for p in problems), problems
    with pytest.raises(ValueError, match="invalid results: .*" + words.replace("(", r"\(")):
        schema.validate_results(df)


@given(results_tables(), hs.data())
@settings(max_examples=40, deadline=None)
def test_a_repeated_row_or_run_is_never_counted_twice(df: pd.DataFrame, data) -> None:
    i = data.draw(hs.integers(0, len(df) - 1))
    twice = pd.concat([df, df.iloc[[i]]], ignore_index=True)
    assert any("a run counted twice" in p for p in schema.results_problems(twice))
    # the same run under a second run id
    first = df[df["run_id"] == df["run_id"].iloc[i]]
    renamed = pd.concat([df, first.assign(run_id="copy")], ignore_index=True)
    assert any("several run_ids" in p for p in schema.results_problems(renamed))


@pytest.mark.parametrize("dtype_value", [True, 1 + 2j])
def test_booleans_and_complex_numbers_are_not_numbers(dtype_value: object) -> None:
    df = synthetic_results(algorithms={"x": 1.0}, layouts=("28",), budgets=(500,), n_failed=0)
    df["error_mm"] = dtype_value
    with pytest.raises(ValueError, match="'error_mm' must hold real numbers, got dtype"):
        schema.validate_results(df)


def test_a_protocol_column_is_text_and_missing_values_are_the_paper_protocol() -> None:
    df = synthetic_results(algorithms={"x": 1.0}, layouts=("28",), budgets=(500,), n_failed=0)
    df["protocol"] = "fair"
    df.loc[df["seed"] == 0, "protocol"] = None
    out = schema.validate_results(df)
    assert set(out.loc[df["seed"] == 0, "protocol"]) == {"paper"}
    assert set(out.loc[df["seed"] != 0, "protocol"]) == {"fair"}


# ---------------------------------------------------------------------------------------------
# Results folders
# ---------------------------------------------------------------------------------------------
@pytest.fixture
def small() -> pd.DataFrame:
    return synthetic_results(
        algorithms={"pso": 90.0, "apf": 99.0},
        layouts=("39",),
        budgets=(500,),
        sequences=("S1_walking",),
        seeds=(0, 1, 2, 3, 4, 5),
        n_frames=3,
        n_failed=1,
    )


def test_a_clean_folder_loads_whole(tmp_path: Path, small: pd.DataFrame) -> None:
    out = _folder(tmp_path, small)
    stored = rf.scan_results(out)
    assert stored.problems == ()
    assert len(stored.table) == len(small)
    assert set(rf.finished_runs(out)) == set(small["run_id"])


def test_a_copied_run_file_counts_once(tmp_path: Path, small: pd.DataFrame) -> None:
    out = _folder(tmp_path, small)
    rid = "pso-39-500-S1_walking-3"
    shutil.copy(out / "runs" / f"{rid}.parquet", out / "runs" / "aaa_copy.parquet")
    stored = rf.scan_results(out)
    (line,) = stored.problems
    assert line.startswith("runs/aaa_copy.parquet: skipped, a duplicate of runs/" + rid)
    assert "same content" in line
    assert len(stored.table) == len(small)
    assert (stored.table["run_id"] == rid).sum() == 3
    # the copy alone (original removed) is still the run, found by the id inside the file
    (out / "runs" / f"{rid}.parquet").unlink()
    stored = rf.scan_results(out)
    assert stored.problems == () and (stored.table["run_id"] == rid).sum() == 3
    assert rf.finished_runs(out)[rid] == "ok"


def test_damaged_foreign_and_impossible_files_are_left_out(
    tmp_path: Path, small: pd.DataFrame
) -> None:
    out = _folder(tmp_path, small)
    runs = out / "runs"
    good = (runs / "pso-39-500-S1_walking-1.parquet").read_bytes()
    (runs / "truncated.parquet").write_bytes(good[: len(good) // 2])
    (runs / "text.parquet").write_text("not parquet", encoding="utf-8")
    pd.DataFrame({"x": [1, 2]}).to_parquet(runs / "foreign.parquet")
    neg = small[small["run_id"] == "pso-39-500-S1_walking-2"].assign(run_id="negative")
    neg.loc[neg.index[0], "error_mm"] = -4.0
    neg.to_parquet(runs / "negative.parquet")
    two = small[small["algorithm"] == "apf"].iloc[:6].assign(algorithm="two", run_id=["p", "q"] * 3)
    two.to_parquet(runs / "two_runs.parquet")
    other = small[small["run_id"] == "pso-39-500-S1_walking-4"].assign(run_id="other-context")
    other.to_parquet(runs / "other.parquet")
    stored = rf.scan_results(out)
    why = {line.split(":", 1)[0]: line for line in stored.problems}
    assert set(why) == {
        "runs/truncated.parquet",
        "runs/text.parquet",
        "runs/foreign.parquet",
        "runs/negative.parquet",
        "runs/two_runs.parquet",
        "runs/other.parquet",
    }
    assert "not a readable Parquet file" in why["runs/truncated.parquet"]
    assert "not a run of mocap_gym.bench" in why["runs/foreign.parquet"]
    assert "'error_mm' must be >= 0" in why["runs/negative.parquet"]
    assert "holds 2 run ids" in why["runs/two_runs.parquet"]
    assert "the same run as runs/pso-39-500-S1_walking-4.parquet" in why["runs/other.parquet"]
    pd.testing.assert_frame_equal(
        stored.table, rf.scan_results(_folder(tmp_path / "b", small)).table
    )


def test_cli_report_warns_and_lists_left_out_files(
    tmp_path: Path, small: pd.DataFrame, capsys: pytest.CaptureFixture[str]
) -> None:
    out = _folder(tmp_path, small)
    shutil.copy(out / "runs" / "pso-39-500-S1_walking-2.parquet", out / "runs" / "dup.parquet")
    (out / "runs" / "bad.parquet").write_bytes(b"PAR1 damaged")
    assert bench_main(["report", str(out), "--no-references"]) == 0
    err = capsys.readouterr().err
    assert "warning: runs/dup.parquet: skipped, a duplicate of" in err
    assert "warning: runs/bad.parquet: skipped, not a readable Parquet file" in err
    md = (out / "report" / "report.md").read_text(encoding="utf-8")
    assert "**2 results file(s) left out**" in md
    assert "- runs: 11 ok, 1 failed" in md


@pytest.mark.parametrize(
    "text",
    ["{not json", "[1, 2]", '"a string"', json.dumps({"format": "mocap_gym.bench results",
     "version": FORMAT_VERSION, "context": {}, "grid": 5})],
)  # fmt: skip
def test_malformed_grid_json_is_one_line_exit_2(
    tmp_path: Path, small: pd.DataFrame, text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    out = _folder(tmp_path, small)
    (out / "grid.json").write_text(text, encoding="utf-8")
    for argv in (["report", str(out)], ["run", "--resume", "--out", str(out), "--dry-run"]):
        assert bench_main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error: ") and "grid.json" in err


def test_a_folder_of_only_bad_files_says_so(tmp_path: Path, capsys) -> None:
    out = _folder(tmp_path, synthetic_results(algorithms={"x": 1.0}, layouts=("28",),
                                              budgets=(500,), sequences=("s",), seeds=(0,)))  # fmt: skip
    for p in (out / "runs").glob("*.parquet"):
        p.write_bytes(b"junk")
    assert bench_main(["report", str(out)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == f"error: {out} holds no finished runs yet (1 file(s) left out)"


# ---------------------------------------------------------------------------------------------
# Bad command lines
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv",
    [
        ["report", "DIR", "--alpha", "5"],
        ["report", "DIR", "--alpha", "0"],
        ["report", "DIR", "--alpha", "nan"],
        ["report", "DIR", "--alpha", "x"],
        ["report"],
        ["run", "--out", "DIR", "--preset", "smoke", "--workers", "0"],
        ["run", "--out", "DIR", "--preset", "smoke", "--executor", "gpu"],
        ["run", "--preset", "smoke"],
        ["run", "--preset", "smoke", "--config", "x.toml", "--out", "DIR"],
        ["list", "everything"],
        ["cost", "--preset", "smoke", "--cores", "0"],
        ["cost", "--preset", "smoke", "--sample-frames", "-2"],
        ["cost"],
        ["perf", "--repeats", "many"],
        ["nosuchcommand"],
        ["report", "DIR", "--bogus"],
    ],
)
def test_bad_options_are_one_line_and_exit_2(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [str(tmp_path) if a == "DIR" else a for a in argv]
    with pytest.raises(SystemExit) as e:
        bench_main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and " error: " in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["run", "--resume", "--out", "DIR/none"], "nothing to resume"),
        (["run", "--preset", "nope", "--out", "DIR/x"], "unknown preset 'nope'"),
        (["run", "--config", "DIR/missing.toml", "--out", "DIR/x"], "missing.toml"),
        (["report", "DIR/none"], "not a results folder"),
        (["cost", "--preset", "nope"], "unknown preset"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    argv: list[str], words: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [a.replace("DIR", str(tmp_path)) for a in argv]
    assert bench_main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and words in err, err


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    where=hs.sampled_from(["grid", "context"]),
    field=hs.sampled_from(["name", "description", "layouts", "budgets", "seeds", "seed", "frames",
                           "backend", "resolution", "model_subject", "algorithms", "protocols"]),
    bad=hs.sampled_from([2.5, {"a": 1}, [{}], [2.5], False]),
)  # fmt: skip
def test_report_refuses_a_grid_json_with_inner_fields_of_the_wrong_type(
    tmp_path_factory, small: pd.DataFrame, where: str, field: str, bad, capsys
) -> None:
    """A grid.json whose grid or context holds a field of a type its writer never writes is one
    line and exit status 2, never a report built on it."""
    out = _folder(tmp_path_factory.mktemp("r"), small)
    meta = json.loads((out / "grid.json").read_text(encoding="utf-8"))
    section = meta[where]
    if field not in section and where == "context":
        field = sorted(section)[len(field) % len(section)]
    good = section.get(field, "absent")
    section[field] = bad
    (out / "grid.json").write_text(json.dumps(meta), encoding="utf-8")
    assert json.dumps(good) != json.dumps(bad)
    assert bench_main(["report", str(out), "--no-references"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "grid.json is malformed" in err
    assert not (out / "report").exists()
