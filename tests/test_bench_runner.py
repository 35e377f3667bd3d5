"""Tests of mocap_gym.bench.runner / executors / cli on a tiny in-memory sequence.

The sequence is built here (a 3-frame, 64x48, 4-camera :class:`ArraySequence` whose masks the
fast renderer draws from a walking-ish root motion), registered under the name ``tiny`` through
:func:`mocap_gym.datasets.resolver.register_sequence`. The factories live in
``tests/mocap_gym_runner_sequences.py``, a module with a name of its own on the tests'
``pythonpath``, so that worker processes find them by ``module:function`` (spawned children
inherit ``sys.path``) whatever else is installed as ``tests``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mocap_gym_runner_sequences import tiny_sequence

from mocap_gym.bench import results_folder as rf
from mocap_gym.bench import runner as rn
from mocap_gym.bench import schema
from mocap_gym.bench.__main__ import main as bench_main
from mocap_gym.bench.executors import ProcessExecutor
from mocap_gym.bench.grid import Grid
from mocap_gym.datasets.resolver import register_sequence, unregister_sequence


@pytest.fixture(autouse=True)
def _tiny():
    register_sequence("tiny", tiny_sequence)
    yield
    unregister_sequence("tiny")


def tiny_grid(**kw) -> Grid:
    base = {
        "name": "tiny",
        "algorithms": ["apf", "cmaes"],
        "layouts": ["39"],
        "budgets": [30],
        "sequences": ["tiny"],
        "seeds": 2,
        "seed": 11,
        "frames": 2,
    }
    base.update(kw)
    return Grid(**base)


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    """A results table without what depends on the machine (wall times)."""
    return df.drop(columns=["wall_s"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    register_sequence("tiny", tiny_sequence)
    out = tmp_path_factory.mktemp("serial")
    summary = rn.run_grid(tiny_grid(), out, executor="serial", progress=False)
    assert summary.completed == 4 and summary.failed == 0
    return rf.load_results(out)


def test_results_follow_the_schema(reference: pd.DataFrame) -> None:
    df = schema.validate_results(reference)
    assert list(reference.columns) == list(rf.COLUMNS)
    assert len(df) == 4 * 2  # 4 runs x 2 frames
    assert (df["status"] == "ok").all() and (df["traceback"] == "").all()
    assert set(df["algorithm"]) == {"apf", "cmaes"} and set(df["seed"]) == {0, 1}
    assert (df["evaluations"] == 30).all()
    # >= 0: under the default protocol (fair) a frame whose start pose fits best keeps it
    assert np.isfinite(df["error_mm"]).all() and (df["error_mm"] >= 0).all()
    assert df.groupby("run_id")["frame"].apply(list).map(lambda f: f == [0, 1]).all()


@pytest.fixture(scope="module")
def pool():
    """One spawned pool of 2 workers for the module (a worker's start-up costs seconds)."""
    with ProcessExecutor(2) as ex:
        yield ex


def test_process_pool_gives_identical_results(
    pool: ProcessExecutor, reference: pd.DataFrame, tmp_path: Path
) -> None:
    summary = rn.run_grid(tiny_grid(), tmp_path, executor=pool, progress=False)
    assert summary.completed == 4, summary.message()
    pd.testing.assert_frame_equal(comparable(rf.load_results(tmp_path)), comparable(reference))


def test_dask_local_cluster_gives_identical_results(
    reference: pd.DataFrame, tmp_path: Path
) -> None:
    pytest.importorskip("distributed")
    summary = rn.run_grid(
        tiny_grid(),
        tmp_path,
        executor="dask",
        workers=2,
        progress=False,
        executor_options={"processes": False},
    )
    assert summary.completed == 4 and summary.executor.startswith("dask (LocalCluster")
    pd.testing.assert_frame_equal(comparable(rf.load_results(tmp_path)), comparable(reference))


def test_resume_runs_only_what_is_missing(reference: pd.DataFrame, tmp_path: Path) -> None:
    first = rn.run_grid(
        tiny_grid(algorithms=["cmaes"]), tmp_path, executor="serial", progress=False
    )
    assert (first.completed, first.skipped) == (2, 0)
    again = rn.run_grid(tiny_grid(), tmp_path, executor="serial", progress=False, resume=True)
    assert (again.completed, again.skipped, again.total) == (2, 2, 4)
    pd.testing.assert_frame_equal(comparable(rf.load_results(tmp_path)), comparable(reference))


def test_finished_grid_does_nothing_and_says_so(reference: pd.DataFrame, tmp_path: Path) -> None:
    rn.run_grid(tiny_grid(), tmp_path, executor="serial", progress=False)
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").iterdir()}
    again = rn.run_grid(tiny_grid(), tmp_path, executor="serial", progress=False)
    assert again.nothing_to_do and "nothing to do" in again.message()
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").iterdir()} == stamps
    assert "nothing to do" in (tmp_path / "bench.log").read_text(encoding="utf-8")
    # a folder written by other code is kept, with a warning in the log
    meta = json.loads((tmp_path / "grid.json").read_text(encoding="utf-8"))
    meta["code"] = {"mocap_gym": "0.0.1", "git": "0123abc"}
    (tmp_path / "grid.json").write_text(json.dumps(meta), encoding="utf-8")
    assert rn.run_grid(tiny_grid(), tmp_path, executor="serial", progress=False).nothing_to_do
    assert "the code changed since" in (tmp_path / "bench.log").read_text(encoding="utf-8")


def test_simulated_kill_loses_only_the_runs_in_flight(
    reference: pd.DataFrame, tmp_path: Path
) -> None:
    rn.run_grid(tiny_grid(), tmp_path, executor="serial", progress=False)
    runs = sorted((tmp_path / "runs").glob("*.parquet"))
    lost = runs[:2]
    for p in lost:  # two runs "in flight" when the driver died: one never written, one half
        p.unlink()
    (tmp_path / "runs" / f".{lost[1].stem}.1234.tmp").write_bytes(b"PAR1 half a file")
    assert len(rf.load_results(tmp_path)) == 4  # the half-written file is not a result
    again = rn.run_grid(tiny_grid(), tmp_path, executor="serial", progress=False, resume=True)
    assert (again.completed, again.skipped) == (2, 2)
    assert not list((tmp_path / "runs").glob(".*"))  # the partial file was swept
    pd.testing.assert_frame_equal(comparable(rf.load_results(tmp_path)), comparable(reference))


def test_a_failing_run_is_recorded_and_the_grid_goes_on(
    reference: pd.DataFrame, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import mocap_gym.tracking.tracker as tracker

    real = tracker.track
    target = reference.query("algorithm == 'cmaes' and seed == 1")["rng_seed"].iloc[0]

    def flaky(*args, **kw):
        if kw["seed"] == target:
            raise FloatingPointError("the optimizer blew up")
        return real(*args, **kw)

    monkeypatch.setattr(tracker, "track", flaky)
    summary = rn.run_grid(tiny_grid(), tmp_path, executor="serial", progress=False)
    assert (summary.completed, summary.failed) == (3, 1)
    df = schema.validate_results(rf.load_results(tmp_path))
    bad = df[df["status"] == "failed"]
    assert len(bad) == 1
    row = bad.iloc[0]
    assert (row["algorithm"], row["seed"], row["frame"]) == ("cmaes", 1, -1)
    assert "FloatingPointError: the optimizer blew up" in row["traceback"]
    assert np.isnan(row["error_mm"])
    assert "FloatingPointError" in (tmp_path / "bench.log").read_text(encoding="utf-8")
    # failed runs count as finished ...
    assert rn.run_grid(tiny_grid(), tmp_path, executor="serial", progress=False).nothing_to_do
    # ... until asked to retry them
    monkeypatch.setattr(tracker, "track", real)
    retry = rn.run_grid(tiny_grid(), tmp_path, executor="serial", progress=False, retry_failed=True)
    assert (retry.completed, retry.failed, retry.skipped) == (1, 0, 3)
    pd.testing.assert_frame_equal(comparable(rf.load_results(tmp_path)), comparable(reference))


def test_a_failing_run_in_a_worker_process(pool: ProcessExecutor, tmp_path: Path) -> None:
    grid = tiny_grid(
        sequences=["tiny", "mocap_gym_runner_sequences:broken_sequence"], algorithms=["apf"]
    )
    summary = rn.run_grid(grid, tmp_path, executor=pool, progress=False)
    assert (summary.completed, summary.failed) == (2, 2)
    df = rf.load_results(tmp_path)
    bad = df[df["status"] == "failed"]
    assert set(bad["sequence"]) == {"broken_sequence"} and (bad["frame"] == -1).all()
    assert bad["traceback"].str.contains("RuntimeError: this sequence cannot be loaded").all()


def test_bad_results_folders_are_refused_before_any_run(tmp_path: Path) -> None:
    grid = tiny_grid()
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("mine", encoding="utf-8")
    with pytest.raises(ValueError, match="not a results folder"):
        rn.run_grid(grid, junk, executor="serial", progress=False)
    old = tmp_path / "old"
    old.mkdir()
    (old / "grid.json").write_text(
        json.dumps({"format": "mocap_gym.bench results", "version": 0, "mocap_gym": "0.0.1"}),
        encoding="utf-8",
    )
    with pytest.raises(ValueError, match=r"incompatible version of mocap_gym\.bench"):
        rn.run_grid(grid, old, executor="serial", progress=False)
    assert not (old / "runs").exists()
    other = tmp_path / "other"
    rn.run_grid(grid.replace(algorithms=["apf"], seeds=1), other, executor="serial", progress=False)
    with pytest.raises(
        ValueError, match=r"another grid context \(frames: \[0, 2\] there, \[0, 1\] here"
    ):
        rn.run_grid(grid.replace(frames=1), other, executor="serial", progress=False)
    with pytest.raises(ValueError, match="nothing to resume"):
        rf.check_results_dir(tmp_path / "new", None, resume=True)


# ---------------------------------------------------------------------------------- CLI
def _config(tmp_path: Path, grid: Grid) -> Path:
    import yaml

    path = tmp_path / "grid.yaml"
    path.write_text(yaml.safe_dump(grid.to_dict()), encoding="utf-8")
    return path


def test_cli_run_report_list(
    reference: pd.DataFrame, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = tiny_grid(sequences=["mocap_gym_runner_sequences:tiny_sequence"])
    config, out = _config(tmp_path, grid), tmp_path / "res"
    argv = [
        "run",
        "--config",
        str(config),
        "--out",
        str(out),
        "--executor",
        "serial",
        "--no-progress",
    ]
    assert bench_main(argv) == 0
    assert "4 ok, 0 failed" in capsys.readouterr().out
    assert bench_main(argv) == 0
    assert "nothing to do" in capsys.readouterr().out
    assert bench_main(["run", "--resume", "--out", str(out), "--dry-run"]) == 0
    assert "4 runs; 4 already in" in capsys.readouterr().out
    assert bench_main(["report", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "## Friedman" in printed and f"report: {out / 'report' / 'report.md'}" in printed
    assert "## Reference floors" in printed
    md = (out / "report" / "report.md").read_text(encoding="utf-8")
    assert "## Reference floors" in md and "hold (no tracking)" in md
    # the in-memory sequence keeps no exact silhouettes: its mask quality is n/a, not 1
    assert "## Mask quality" in md
    quality = pd.read_csv(out / "report" / "tables" / "mask_quality.csv")
    assert len(quality) == 1 and quality.iloc[0, 2:].isna().all()
    assert bench_main(["list"]) == 0
    printed = capsys.readouterr().out
    assert "quick" in printed and "cmaes" in printed and "options:" in printed
    # bad input: exit status 2, a clear message, nothing run
    assert bench_main(["run", "--preset", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("sub", ["run", "report", "list"])
def test_every_subcommand_has_help(sub: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        bench_main([sub, "--help"])
    assert e.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_kill_9_of_the_driver_then_resume(reference: pd.DataFrame, tmp_path: Path) -> None:
    """A real SIGKILL of `python -m mocap_gym.bench run` mid-grid, then `run --resume`."""
    grid = tiny_grid(sequences=["mocap_gym_runner_sequences:tiny_sequence"], seeds=4, budgets=[200])
    config, out = _config(tmp_path, grid), tmp_path / "res"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), *sys.path])}
    cmd = [
        sys.executable,
        "-m",
        "mocap_gym.bench",
        "run",
        "--config",
        str(config),
        "--out",
        str(out),
        "--executor",
        "serial",
        "--no-progress",
    ]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list((out / "runs").glob("*.parquet"))) >= 2:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    kept = rf.finished_runs(out)
    assert 1 <= len(kept) <= 8
    # resume in this process (the same code path as the command line)
    assert (
        bench_main(["run", "--resume", "--out", str(out), "--executor", "serial", "--no-progress"])
        == 0
    )
    df = rf.load_results(out)
    assert df["run_id"].nunique() == 8 and (df["status"] == "ok").all()
    # the runs written before the kill are byte-for-byte what a single run writes
    ref = rn.run_grid(grid, tmp_path / "ref", executor="serial", progress=False)
    assert ref.completed == 8
    pd.testing.assert_frame_equal(comparable(df), comparable(rf.load_results(tmp_path / "ref")))


@pytest.mark.slow
def test_a_worker_killed_is_recorded_and_the_pool_restarts(tmp_path: Path) -> None:
    grid = tiny_grid(
        sequences=["tiny", "mocap_gym_runner_sequences:dying_sequence"], algorithms=["apf"]
    )
    summary = rn.run_grid(grid, tmp_path, executor="process", workers=2, progress=False)
    assert (summary.completed, summary.failed) == (2, 2)
    df = rf.load_results(tmp_path)
    bad = df[df["status"] == "failed"]
    assert set(bad["sequence"]) == {"dying_sequence"}
    assert bad["traceback"].str.contains("worker process died").all()
    assert (df[df["status"] == "ok"]["sequence"] == "tiny").all()


_TELLS = [0]


def crash_mid_run(parametrization, budget=None, num_workers=1):
    """A nevergrad OnePlusOne whose ``tell`` raises inside nevergrad once 45 evaluations have
    been told since the test registered it: in the second frame of a budget-30 run."""
    import nevergrad as ng

    opt = ng.optimizers.OnePlusOne(parametrization, budget=budget, num_workers=num_workers)
    real = opt._internal_tell_candidate

    def tell(candidate, loss):
        _TELLS[0] += 1
        if _TELLS[0] > 45:
            raise ArithmeticError("nevergrad blew up mid-run")
        real(candidate, loss)

    opt._internal_tell_candidate = tell
    return opt


def test_an_optimizer_crashing_inside_nevergrad_is_a_failed_run(tmp_path: Path) -> None:
    import nevergrad as ng

    ng.optimizers.registry["CrashMidRun"] = crash_mid_run
    _TELLS[0] = 0
    try:
        grid = tiny_grid(algorithms=["ng:CrashMidRun", "apf"], seeds=1)
        summary = rn.run_grid(grid, tmp_path, executor="serial", progress=False)
    finally:
        ng.optimizers.registry.pop("CrashMidRun")
    assert (summary.completed, summary.failed) == (1, 1)
    failed = schema.failed_runs(rf.load_results(tmp_path))
    assert list(failed["algorithm"]) == ["ng:CrashMidRun"]
    # the adapter names the optimizer and keeps nevergrad's own message
    assert failed["error"].iloc[0].startswith("optimizers.nevergrad_adapter.NevergradError")
    assert failed["error"].iloc[0].endswith("ArithmeticError: nevergrad blew up mid-run")
    # frame 0 ended (29 of its 30 evaluations told to the optimizer: fair pays the start pose
    # from the budget), frame 1 crashed mid-frame
    assert _TELLS[0] == 46
    assert "nevergrad blew up mid-run" in (tmp_path / "bench.log").read_text(encoding="utf-8")


def test_anytime_logs_of_a_grid(tmp_path: Path) -> None:
    """``anytime = true``: every evaluation of every frame reaches IOHprofiler logs."""
    from mocap_gym.bench.anytime import read_ioh
    from mocap_gym.tracking.tracker import track

    register_sequence("tiny", tiny_sequence)
    grid = tiny_grid(algorithms=["cmaes"], seeds=1, anytime=True)
    summary = rn.run_grid(grid, tmp_path, executor="serial", progress=False)
    assert summary.completed == 1
    logs = read_ioh(tmp_path / "anytime")
    assert set(logs["instance"]) == {0, 1}  # one IOH instance per frame
    for _, run in logs.groupby(["instance", "run"]):
        f = run["best_fitness"].to_numpy()
        assert np.all(np.diff(f) <= 0)  # best-so-far never gets worse
        assert run["evaluations"].max() == 30
    # the last best-so-far of each frame is the frame's best fitness in the results
    res = rf.load_results(tmp_path)
    last = logs.sort_values("evaluations").groupby("instance")["best_fitness"].last()
    np.testing.assert_allclose(last.to_numpy(), res.sort_values("frame")["best_fitness"])
    # the traces are those track(record=True) gives for the same run
    spec = grid.runs()[0]
    again = track(
        tiny_sequence(), "cmaes", protocol="fair", budget=30, seed=spec.rng_seed,
        frames=slice(0, 2), record=True,
    )  # fmt: skip
    assert [len(f) for f, _ in again.traces] == [30, 30]
    assert again.traces[0][0].min() == pytest.approx(last.iloc[0])
