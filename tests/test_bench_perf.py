"""``bench perf``'s tracking section: what it measures and how it refuses bad options."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mocap_gym.bench.__main__ import main as bench_main
from mocap_gym.bench.perf_tracking import run_tracking


def test_tracking_records_split_a_frame_into_fitness_and_the_rest():
    records = run_tracking(("pso", "h-de"), (60,), frames=2)
    assert [r.algorithm for r in records] == ["pso", "h-de"]
    for r in records:
        assert r.section == "tracking" and r.budget == 60 and r.frames == 2
        assert r.evaluations_per_frame == 60
        # the fitness is timed inside the frame: it cannot take longer than the frame
        assert 0 < r.fitness_ms_per_frame <= r.ms_per_frame
        assert r.ratio == pytest.approx(r.ms_per_frame / r.fitness_ms_per_frame)
        assert r.fitness_ms_per_eval == pytest.approx(r.fitness_ms_per_frame / 60)
        assert r.mean_error_mm > 0


def test_tracking_only_writes_tracking_records(tmp_path: Path):
    # in a process of its own: `perf` limits numba, BLAS and OpenCV to one thread for the whole
    # process (environment variables included), which must not leak into the other tests
    out = tmp_path / "perf.json"
    argv = ["perf", "--tracking-only", "--track-frames", "1", "--track-budgets", "60",
            "--track-algorithms", "apf", "--json", str(out)]  # fmt: skip
    done = subprocess.run(
        [sys.executable, "-m", "mocap_gym.bench", *argv], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    rows = json.loads(out.read_text())
    assert [(r["section"], r["algorithm"], r["budget"]) for r in rows] == [("tracking", "apf", 60)]
    assert "ratio" in done.stdout


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["perf", "--track-frames", "0"], "--track-frames"),
        (["perf", "--track-budgets", "500,x"], "--track-budgets"),
        (["perf", "--track-budgets", "0"], "--track-budgets"),
        (["perf", "--track-algorithms", "nosuch"], "unknown algorithm 'nosuch'"),
        (["perf", "--track-algorithms", ","], "at least one"),
        (["perf", "--no-tracking", "--tracking-only"], "exclude each other"),
        (["perf", "--tracking-only", "--track-sequence", "builtin-small/nosuch"], "nosuch"),
        (["perf", "--track-sequence", "builtin-small"], "must name one sequence"),
    ],
)
def test_bad_tracking_options_are_one_line_and_exit_2(argv, words, capsys):
    assert bench_main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and words in err, err
