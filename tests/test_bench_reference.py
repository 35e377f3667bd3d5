"""Tests of the reference floors (mocap_gym.bench.reference) and their report section."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mocap_gym.bench import schema
from mocap_gym.bench.aggregate import treatment_labels
from mocap_gym.bench.grid import Grid
from mocap_gym.bench.reference import (
    REFERENCE_COLUMNS,
    compare_with_references,
    reference_table,
)
from mocap_gym.bench.report import write_report
from mocap_gym.datasets.resolver import register_sequence, unregister_sequence
from mocap_gym.problem import SequenceProblem
from mocap_gym.tracking.tracker import hold_baseline

from mocap_gym_bench_synthetic import synthetic_results
from mocap_gym_testkit import make_toy_sequence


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
        tr = SequenceProblem(toy, layout=layout)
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
    ok = schema.ok_frames(df)
    keys = ok[["sequence", "layout", "frame"]].drop_duplicates()
    refs = keys.assign(
        protocol=schema.protocols(df)[0], hold_error_mm=123.0, hold_fitness=0.4, truth_error_mm=0.0,
        truth_fitness=0.1, optimum_error_mm=100.0, optimum_fitness=0.05,
    )[list(REFERENCE_COLUMNS)]  # fmt: skip
    md = write_report(df, tmp_path, references=refs).read_text(encoding="utf-8")
    assert "## Reference floors" in md and "hold (no tracking)" in md
    assert "123.0 / 123.0" in md
    assert "## Does each sequence show tracking?" in md
    shown = pd.read_csv(tmp_path / "tables" / "tracking_shown.csv")
    assert set(shown["sequence"]) == set(ok["sequence"])
    assert np.allclose(shown["optimum_over_hold"], 100.0 / 123.0)
    for _, r in shown.iterrows():  # one sentence per (layout, budget, sequence)
        assert f"**{r['sequence']} ({r['layout']} DOF, {r['budget']} evaluations)" in md
    names = ("references", "reference_floors", "reference_comparison", "tracking_shown")
    for name in (*names, "reference_comparison_by_sequence"):
        assert (tmp_path / "tables" / f"{name}.csv").is_file()
    comp = pd.read_csv(tmp_path / "tables" / "reference_comparison.csv")
    assert set(comp["treatment"]) == set(treatment_labels(ok))
    per = pd.read_csv(tmp_path / "tables" / "reference_comparison_by_sequence.csv")
    assert set(per["sequence"]) == set(ok["sequence"])
    assert per["frames"].sum() == comp["frames"].sum()
    plain = write_report(df, tmp_path / "plain").read_text(encoding="utf-8")
    assert "## Reference floors" not in plain and "hold (no tracking)" not in plain
    assert "## Does each sequence show tracking?" not in plain


def test_references_follow_the_grid_frames(toy) -> None:
    grid = Grid(
        name="win", algorithms=["random"], layouts=["51"], budgets=[10],
        sequences=["toyref"], seeds=1, frames=(1, 3),
    )  # fmt: skip
    refs = reference_table(grid.runs())
    assert refs["frame"].tolist() == [1, 2]
    tr = SequenceProblem(toy, layout="51")
    # a track over frames 1..2 starts from frame 0's truth: that is the pose held
    expect = [tr.error_mm(toy.poses[0], t) for t in (1, 2)]
    np.testing.assert_allclose(refs["hold_error_mm"], expect)
    np.testing.assert_allclose(hold_baseline(tr, frames=slice(1, 3)), expect)


def _shown_case():
    refs = pd.DataFrame(
        {
            "sequence": ["walk"] * 2 + ["wave"] * 2, "layout": "39", "protocol": "fair",
            "frame": [0, 1, 0, 1], "hold_error_mm": [100.0, 300.0, 10.0, 14.0],
            "hold_fitness": 0.5, "truth_error_mm": 0.0, "truth_fitness": 0.1,
            "optimum_error_mm": [5.0, np.nan, 8.0, np.nan], "optimum_fitness": 0.05,
        }
    )  # fmt: skip
    frames = pd.DataFrame(
        {
            "treatment": ["a", "a", "b", "b"] * 2, "layout": "39", "budget": 500,
            "protocol": "fair", "sequence": ["walk"] * 4 + ["wave"] * 4,
            "frame": [0, 1] * 4,
            "error_mm": [20.0, 40.0, 90.0, 110.0, 11.0, 13.0, 9.0, 11.0],
            "fitness": 0.1,
        }
    )  # fmt: skip
    return frames, refs


def test_tracking_shown_by_hand(tmp_path: Path) -> None:
    from mocap_gym.bench.report_references import tracking_shown_section, tracking_shown_table

    frames, refs = _shown_case()
    t = tracking_shown_table(frames, refs).set_index("sequence")
    walk, wave = t.loc["walk"], t.loc["wave"]
    assert walk["best"] == "a" and walk["best_error_mm"] == pytest.approx(30.0)
    assert walk["hold_error_mm"] == pytest.approx(200.0)
    assert walk["best_over_hold"] == pytest.approx(0.15) and walk["verdict"] == "shows tracking"
    assert walk["optimum_error_mm"] == pytest.approx(5.0)  # the frames searched only
    assert wave["best"] == "b" and wave["best_over_hold"] == pytest.approx(10.0 / 12.0)
    assert wave["verdict"] == "beaten, not halved"
    # the optimum against holding still on the frame it was searched on (frame 0: 10 mm)
    assert wave["optimum_over_hold"] == pytest.approx(8.0 / 10.0)
    assert walk["optimum_over_hold"] == pytest.approx(5.0 / 100.0)
    md = "\n".join(tracking_shown_section(frames, refs, tmp_path))
    assert "**walk (39 DOF, 500 evaluations): shows tracking**" in md
    assert "**wave (39 DOF, 500 evaluations): every tracker's error is above half" in md
    assert "no search can be expected to halve" in md
    assert "under `fair`" not in md  # one protocol: not named
    assert "model's reach" not in md  # the layout reaches the truth exactly
    far = refs.assign(truth_error_mm=np.where(refs["sequence"] == "wave", 3.0, 0.0))
    md = "\n".join(tracking_shown_section(frames, far, tmp_path))
    assert "The 39-DOF model's reach is itself 3.0 mm off (0.25 of holding still)" in md
    assert md.count("model's reach is itself") == 1  # walk shows tracking: no diagnosis
    assert tracking_shown_table(frames, far).set_index("sequence").loc[
        "wave", "truth_over_hold"
    ] == pytest.approx(3.0 / 12.0)
    worse = frames.assign(error_mm=frames["error_mm"] + 10.0)
    again = tracking_shown_table(worse, refs).set_index("sequence")
    assert again.loc["wave", "verdict"] == "not beaten"
    assert walk["best_fits_truth"] == pytest.approx(1.0)  # fitness 0.1 <= the truth's 0.1
    # the optimum allows halving: the estimates' fit says which part falls short
    near = refs.assign(optimum_error_mm=refs["optimum_error_mm"] / 4.0)
    md = "\n".join(tracking_shown_section(frames, near, tmp_path))
    assert "not the search, keeps them from the truth" in md and "falls short" not in md
    loose = frames.assign(fitness=np.where(frames["frame"] == 0, 0.2, 0.05))  # worse on frame 0
    shown = tracking_shown_table(loose, near).set_index("sequence")
    assert shown.loc["wave", "best_fits_truth"] == pytest.approx(0.5)
    md = "\n".join(tracking_shown_section(frames.assign(fitness=0.3), near, tmp_path))
    assert "worse than the true pose on 100% of the frames: the search is what falls short" in md
    still = refs.assign(hold_error_mm=0.0)  # a subject that never leaves the start pose
    md = "\n".join(tracking_shown_section(frames, still, tmp_path))
    assert md.count("nothing to track") == 2 and "inf" not in md and "nan" not in md


def test_references_are_matched_per_protocol() -> None:
    frames, refs = _shown_case()
    other = refs.assign(protocol="skinned", truth_fitness=0.3, optimum_error_mm=1.0)
    both = pd.concat([refs, other], ignore_index=True)
    frames2 = pd.concat([frames, frames.assign(protocol="skinned")], ignore_index=True)
    frames2["treatment"] = frames2["treatment"] + "@" + frames2["protocol"]
    comp = compare_with_references(frames2, both).set_index("treatment")
    # each run is read against its own protocol's fitness of the truth
    assert comp.loc["a@fair", "mean_fitness_gap"] == pytest.approx(0.0)
    assert comp.loc["a@skinned", "mean_fitness_gap"] == pytest.approx(-0.2)
    assert comp["frames"].tolist() == [4, 4, 4, 4]
    # results without a protocol column still match (one reference row per frame)
    plain = compare_with_references(frames.drop(columns="protocol"), both)
    assert plain["frames"].tolist() == [4, 4]


def test_reference_table_per_protocol_and_optimum(toy) -> None:
    from mocap_gym.problem import get_protocol

    fair = get_protocol("fair")

    skinned = fair.replace(name="fair-skinned", geometry="skinned").to_dict()
    wider = fair.replace(name="fair-wide", rotation_radius=0.8).to_dict()
    xor = fair.replace(name="fair-xor", fitness="xor").to_dict()
    grid = Grid(
        name="pp", protocols=["fair", skinned, wider, xor], algorithms=["random"], layouts=["51"],
        budgets=[10], sequences=["toyref"], seeds=1,
    )  # fmt: skip
    refs = reference_table(grid.runs(), optimum_frames=2)  # 4 frames: every 2nd
    assert list(refs.columns) == list(REFERENCE_COLUMNS)
    by = {p: r.sort_values("frame") for p, r in refs.groupby("protocol")}
    assert sorted(by) == ["fair", "fair-skinned", "fair-wide", "fair-xor"]
    # the masks are the rigid model's own silhouettes: exact for `parts`, not for `skinned`
    np.testing.assert_allclose(by["fair"]["truth_fitness"], 0.0, atol=1e-12)
    assert (by["fair-skinned"]["truth_fitness"] > 0.01).all()
    # the search radius does not change how a pose scores: one computation serves both
    cols = ["hold_error_mm", "truth_fitness", "optimum_error_mm", "optimum_fitness"]
    pd.testing.assert_frame_equal(
        by["fair"][cols].reset_index(drop=True), by["fair-wide"][cols].reset_index(drop=True)
    )
    np.testing.assert_allclose(by["fair"]["hold_error_mm"], by["fair-skinned"]["hold_error_mm"])
    # the optimum on every 2nd frame (0 and 2), NaN elsewhere, scored by each protocol's own
    # fitness as the truth is (xor too); at the exact masks: the truth
    for r in by.values():
        searched = r["optimum_error_mm"].notna().to_numpy()
        assert searched.tolist() == [True, False, True, False]
        assert (r["optimum_fitness"].to_numpy()[searched] <= r["truth_fitness"][searched]).all()
    np.testing.assert_allclose(by["fair"]["optimum_error_mm"].dropna(), 0.0, atol=1e-9)
    none = reference_table(grid.runs()[:1], optimum_frames=None)
    assert none["optimum_error_mm"].isna().all()


def test_reference_floors_read_the_optimum_against_the_truth_on_the_same_frames(tmp_path):
    """The optimum is searched on some frames only: its fitness is compared with the truth's
    (and its error with holding still's) on those frames, not with means over all frames."""
    from mocap_gym.bench.report_references import reference_section

    frames, refs = _shown_case()
    # the truth fits frame 0 (searched) better than frame 1 (not searched)
    refs = refs.assign(truth_fitness=np.where(refs["frame"] == 0, 0.06, 0.2))
    reference_section(frames, refs, tmp_path)
    floors = pd.read_csv(tmp_path / "reference_floors.csv").set_index("sequence")
    for seq in ("walk", "wave"):
        r = floors.loc[seq]
        assert r["truth_fitness"] == pytest.approx(0.13)  # all frames
        assert r["optimum_frames"] == 1
        assert r["optimum_truth_fitness"] == pytest.approx(0.06)  # frame 0 only
        assert r["optimum_fitness"] <= r["optimum_truth_fitness"]
    assert floors.loc["walk", "optimum_hold_error_mm"] == pytest.approx(100.0)
    assert floors.loc["wave", "optimum_hold_error_mm"] == pytest.approx(10.0)


def test_reference_table_on_several_processes_is_the_same(tmp_path: Path) -> None:
    """``workers`` > 1 computes the floors on a process pool: the same table as one process."""
    from mocap_gym.datasets.formats.disk import save_sequence

    folder = save_sequence(make_toy_sequence(n_frames=3, size=(96, 72), seed=5), tmp_path / "toy")
    grid = Grid(
        name="par", algorithms=["random"], layouts=["51", "28"], budgets=[10],
        sequences=[str(folder)], seeds=1,
    )  # fmt: skip
    one = reference_table(grid.runs(), optimum_frames=2)
    two = reference_table(grid.runs(), optimum_frames=2, workers=2)
    pd.testing.assert_frame_equal(one, two)
    assert one["optimum_error_mm"].notna().sum() == 2 * 2
    with pytest.raises(ValueError, match="workers"):
        reference_table(grid.runs(), workers=0)
