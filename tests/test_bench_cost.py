"""``bench cost``: measured cells and the projection arithmetic."""

from __future__ import annotations

import json

import pytest

from mocap_gym.bench.__main__ import main
from mocap_gym.bench.cost import project
from mocap_gym.bench.grid import Grid


def test_projection_arithmetic():
    grid = Grid.preset("paper")
    cells = [{"s_per_frame": 1.0}] * 48
    p = project(grid, cells, frames_per_sequence=120, cores=40)
    assert p["frames_per_cell"] == 9 * 30 * 120
    assert p["cpu_hours"] == pytest.approx(48 * 9 * 30 * 120 / 3600)
    assert p["wall_hours"] == pytest.approx(p["cpu_hours"] / 40)


def test_cost_command_on_smoke(tmp_path, capsys):
    out = tmp_path / "cost.json"
    assert main(["cost", "--preset", "smoke", "--cores", "4", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert {c["algorithm"] for c in data["cells"]} == {"apf", "cmaes"}
    assert all(c["s_per_frame"] > 0 for c in data["cells"])
    assert data["projection"]["frames_per_cell"] == 1 * 2 * 2
    assert "CPU-hours" in capsys.readouterr().out
    assert main(["cost", "--preset", "nope"]) == 2
