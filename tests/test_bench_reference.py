"""Tests of the reference floors (mocap_gym.bench.reference) and their report section."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mocap_gym.bench import stats as st
from mocap_gym.bench.grid import Grid, register_sequence, unregister_sequence
from mocap_gym.bench.reference import (
    REFERENCE_COLUMNS,
    compare_with_references,
    reference_table,
)
from mocap_gym.bench.report import write_report
from mocap_gym.envs.problem import Tracking
from mocap_gym.tracking.tracker import hold_baseline
from tests.bench_synthetic import synthetic_results
from tests.conftest import make_toy_sequence


@pytest.fixture(scope="module")
def toy():
    seq = make_toy_sequence(n_frames=4, size=(96, 72), seed=3)
    register_sequence("toyref", lambda: seq)
    yield seq
    unregister_sequence("toyref")


def _specs(layouts=("51", "28")):
    grid = Grid(
        name="ref",
        algorithms=["random"],
        layouts=list(layouts),
        budgets=[10],
        sequences=["toyref"],
        seeds=2,
        seed=1,
    )
    return grid.runs()


def test_reference_table_matches_the_definitions(toy) -> None:
    refs = reference_table(_specs())
    assert list(refs.columns) == list(REFERENCE_COLUMNS)
    assert len(refs) == 2 * len(toy)  # one row per (layout, frame), not per seed
    for layout in ("51", "28"):
        r = refs[refs["layout"] == layout].sort_values("frame")
        tr = Tracking(toy, layout=layout)
        np.testing.assert_allclose(r["hold_error_mm"], hold_baseline(tr))
        # the masks are the model's own ideal silhouettes: the full truth fits exactly
        lay = tr.layout  # the reachable truth: the other DOF held at the start pose
        truth = lay.to_full(lay.from_full(toy.poses), base=toy.initial_pose)
        expect = [tr.problem(t, truth[t], 1).start_fitness for t in range(len(toy))]
        np.testing.assert_allclose(r["truth_fitness"], expect, atol=1e-12)
        held = [tr.problem(t, toy.initial_pose, 1).start_fitness for t in range(len(toy))]
        np.testing.assert_allclose(r["hold_fitness"], held, atol=1e-12)
    full = refs[refs["layout"] == "51"]
    assert np.allclose(full["truth_fitness"], 0.0) and np.allclose(full["truth_error_mm"], 0.0)
    # the frame-0 start is the truth: holding it costs nothing there, and later frames move
    assert full["hold_error_mm"].iloc[0] == pytest.approx(0.0, abs=1e-9)
    assert (full["hold_error_mm"].iloc[1:] > 1.0).all()
    # 28 DOF cannot follow every joint of the toy motion: once the other DOF have moved away
    # from the start pose (where the runs hold them) its reachable truth has an error
    low = refs[refs["layout"] == "28"].sort_values("frame")
    assert low["truth_error_mm"].iloc[0] == pytest.approx(0.0, abs=1e-9)
    assert (low["truth_error_mm"].iloc[1:] > 0.5).all()
    assert (low["truth_fitness"].iloc[1:] > 0.0).all()


def test_references_without_a_true_pose(toy) -> None:
    from mocap_gym.datasets.sequence import ArraySequence

    seq = ArraySequence(
        "nopose", toy.rig, toy._masks, toy.markers, fps=60.0,
        initial_pose=toy.initial_pose, subject="S1",
    )  # fmt: skip
    register_sequence("nopose", lambda: seq)
    try:
        grid = Grid(
            name="np", algorithms=["random"], layouts=["39"], budgets=[10],
            sequences=["nopose"], seeds=1,
        )  # fmt: skip
        refs = reference_table(grid.runs())
    finally:
        unregister_sequence("nopose")
    assert refs["truth_fitness"].isna().all() and refs["truth_error_mm"].isna().all()
    assert refs["hold_error_mm"].notna().all() and refs["hold_fitness"].notna().all()


def test_conflicting_settings_are_refused(toy) -> None:
    a = _specs(("39",))[0]
    b = type(a)(**{**a.__dict__, "resolution": (48, 36)})
    with pytest.raises(ValueError, match="differ in source, backend, resolution"):
        reference_table([a, b])


def test_compare_with_references_counts_by_hand() -> None:
    refs = pd.DataFrame(
        {
            "sequence": "s", "layout": "39", "frame": [0, 1, 2, 3],
            "hold_error_mm": [0.0, 10.0, 20.0, 30.0], "hold_fitness": 0.5,
            "truth_error_mm": 0.0, "truth_fitness": [0.1, 0.1, 0.2, 0.2],
        }
    )  # fmt: skip
    frames = pd.DataFrame(
        {
            "treatment": "x", "layout": "39", "budget": 100, "sequence": "s",
            "frame": [0, 1, 2, 3], "error_mm": [5.0, 5.0, 25.0, 40.0],
            "fitness": [0.05, 0.2, 0.2, 0.3],
        }
    )  # fmt: skip
    c = compare_with_references(frames, refs).iloc[0]
    assert c["frames"] == 4
    assert c["mean_error_mm"] == pytest.approx(18.75)
    assert c["mean_hold_error_mm"] == pytest.approx(15.0)
    assert c["beats_hold"] == pytest.approx(0.25)  # only frame 1 (5 < 10)
    assert c["mean_fitness_gap"] == pytest.approx((-0.05 + 0.1 + 0.0 + 0.1) / 4)
    assert c["fits_as_well_as_truth"] == pytest.approx(0.5)  # frames 0 and 2
    assert c["error_when_fitting_truth_mm"] == pytest.approx(15.0)


def test_report_has_the_reference_section(tmp_path: Path) -> None:
    df = synthetic_results()
    ok = st.ok_frames(df)
    keys = ok[["sequence", "layout", "frame"]].drop_duplicates()
    refs = keys.assign(
        hold_error_mm=123.0, hold_fitness=0.4, truth_error_mm=0.0, truth_fitness=0.1
    )[list(REFERENCE_COLUMNS)]
    md = write_report(df, tmp_path, references=refs).read_text(encoding="utf-8")
    assert "## Reference floors" in md and "hold (no tracking)" in md
    assert "123.0 / 123.0" in md
    names = ("references", "reference_floors", "reference_comparison")
    for name in (*names, "reference_comparison_by_sequence"):
        assert (tmp_path / "tables" / f"{name}.csv").is_file()
    comp = pd.read_csv(tmp_path / "tables" / "reference_comparison.csv")
    assert set(comp["treatment"]) == set(st.treatment_labels(ok))
    per = pd.read_csv(tmp_path / "tables" / "reference_comparison_by_sequence.csv")
    assert set(per["sequence"]) == set(ok["sequence"])
    assert per["frames"].sum() == comp["frames"].sum()
    plain = write_report(df, tmp_path / "plain").read_text(encoding="utf-8")
    assert "## Reference floors" not in plain and "hold (no tracking)" not in plain


def test_references_follow_the_grid_frames(toy) -> None:
    grid = Grid(
        name="win", algorithms=["random"], layouts=["51"], budgets=[10],
        sequences=["toyref"], seeds=1, frames=(1, 3),
    )  # fmt: skip
    refs = reference_table(grid.runs())
    assert refs["frame"].tolist() == [1, 2]
    tr = Tracking(toy, layout="51")
    # a track over frames 1..2 starts from frame 0's truth: that is the pose held
    expect = [tr.error_mm(toy.poses[0], t) for t in (1, 2)]
    np.testing.assert_allclose(refs["hold_error_mm"], expect)
    np.testing.assert_allclose(hold_baseline(tr, frames=slice(1, 3)), expect)
