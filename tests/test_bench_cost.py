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


def test_each_protocol_is_its_own_cell(tmp_path):
    """A grid under two protocols costs twice one under either: each is measured under its own
    protocol (radii, fitness, rules), not under the default."""
    grid = Grid(
        algorithms=["cmaes"], layouts=["28"], budgets=[20], sequences=["builtin-small/S1_walking"],
        seeds=1, frames=(0, 2), protocols=["paper", "mmocap"],
    )  # fmt: skip
    from mocap_gym.bench.cost import measure_cells

    cells = measure_cells(grid, sample_frames=1)
    assert [c["protocol"] for c in cells] == ["paper", "mmocap"]
    p = project(grid, cells, frames_per_sequence=2, cores=1)
    assert p["cells"] == 2
    assert p["cpu_hours"] == pytest.approx(sum(c["s_per_frame"] for c in cells) * 2 / 3600)
