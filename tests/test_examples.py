"""Every example runs on the small built-in suite (with small budgets)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_track_hcmaes(capsys):
    load("track_hcmaes").main(["--budget", "60", "--frames", "3"])
    out = capsys.readouterr().out
    assert "h-cmaes on builtin-small/S1_walking" in out
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert [int(r[0]) for r in rows] == [0, 1, 2]
    assert all(np.isfinite(float(r[1])) for r in rows)


def test_custom_optimizer(capsys):
    module = load("custom_optimizer")
    module.main(["--budget", "60", "--frames", "2", "--seeds", "1"])
    out = capsys.readouterr().out
    for name in ("apf", "one-plus-lambda", "h-one-plus-lambda"):
        assert f"{name}: mean error" in out
    # the plug-in (class + registration) really is under 30 lines
    text = (EXAMPLES / "custom_optimizer.py").read_text()
    block = text.split("# ---- the whole optimizer")[1].split("# ---- that's all")[0]
    assert len(block.strip().splitlines()) < 30
    assert module.OnePlusLambda.name == "one-plus-lambda"


def test_random_agent(capsys):
    load("random_agent").main(["--episodes", "2", "--budget", "20"])
    out = capsys.readouterr().out
    assert "frame 0:" in out
    assert "frame 1:" in out


def test_learn_step_size(tmp_path):
    out = load("learn_step_size").main(
        [
            "--budget",
            "40",
            "--frames",
            "1",
            "--generations",
            "1",
            "--popsize",
            "2",
            "--seeds",
            "1",
            "--json",
            str(tmp_path / "r.json"),
            "--suite",  # the 10-frame first suite: nine sequences generate in seconds
            "builtin-v1-small",
        ]
    )
    assert (tmp_path / "r.json").exists()
    assert len(out["policy"]) == 11
    assert {r["algorithm"] for r in out["table"]} == {"cmaes", "cmaes+policy"}
    assert set(out["wilcoxon"]) == {"error_mm", "fitness"}


@pytest.fixture(autouse=True, scope="module")
def _registry_clean():
    yield
    from optimizers import registry

    registry._REGISTRY.pop("one-plus-lambda", None)


def test_error_sources(capsys):
    rows = load("error_sources").main(
        ["--sequences", "builtin-small/S2_gesturing", "--algorithms", "h-cmaes",
         "--budget", "60", "--frames", "2", "--seeds", "1"]
    )  # fmt: skip
    assert [r["masks"] for r in rows] == ["bgs", "ideal", "model"]
    assert all(np.isfinite(r["error_mm"]) and r["error_mm"] >= 0 for r in rows)
    out = capsys.readouterr().out
    assert "mask IoU bgs vs ideal" in out and "mean error (mm) over sequences" in out


def test_per_joint_error(capsys):
    module = load("per_joint_error")
    module.main(["--algorithm", "h-de", "--budget", "40", "--frames", "3"])
    out = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: [float(x) for x in line.split()[1:]] for line in out[2:]}
    assert len(rows) == 16 and "r_wrist" in rows and "mean" in rows
    assert all(np.isfinite(v).all() and min(v) >= 0 for v in rows.values())
    hold = [v[1] for k, v in rows.items() if k != "mean"]
    assert rows["mean"][1] == pytest.approx(np.mean(hold), abs=0.06)  # printed to 0.1 mm


def test_aids_wall_time(capsys):
    out = load("aids_wall_time").main(["--budget", "80", "--frames", "1", "--repeats", "1"])
    assert set(out) == {"h-cmaes", "h-pso", "h-de", "apf", "psapf"}
    for row in out.values():
        assert row["fair"] == 1.0 and row["fair_s_per_frame"] > 0
        assert {"aided", "fair+carry", "fair+split", "fair+all-aids"} <= set(row)


def test_sequence_floors(capsys):
    rows = load("sequence_floors").main(
        ["--sequences", "S2_gesturing,S1_walking", "--every", "30", "--evaluations", "48"]
    )
    assert [r["sequence"] for r in rows] == ["S1_walking", "S2_gesturing"]
    for r in rows:
        assert r["searched"] == 2 and r["hold_mm"] > r["optimum_mm"] >= 0.0
        assert r["optimum_over_hold"] == pytest.approx(r["optimum_mm"] / r["hold_mm"])
    out = capsys.readouterr().out
    assert "| S2_gesturing | 85.2 |" in out and "optimum / hold" in out  # version 4: 143_25
    with pytest.raises(SystemExit, match="none of them"):
        load("sequence_floors").main(["--sequences", "S9_flying"])


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_example_grids_load(path):
    from mocap_gym.bench.grid import Grid

    grid = Grid.load(path)
    assert grid.protocols and grid.algorithms
    if any(s.startswith("./") for s in map(str, grid.sequences)):
        return  # a recording its comments say how to build: its runs need that folder
    runs = grid.runs()
    assert runs and len({r.run_id for r in runs}) == len(runs)
    assert all(r.protocol in {p.name for p in grid.protocols} for r in runs)
