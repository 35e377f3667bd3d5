"""The bench report's mask quality: per sequence, the masks against the exact silhouettes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mocap_gym.bench.grid import Grid
from mocap_gym.bench.reference import MASK_QUALITY_COLUMNS, mask_quality_table
from mocap_gym.bench.report import write_report
from mocap_gym.datasets.resolver import register_sequence, unregister_sequence
from mocap_gym.datasets.synthetic.noise import sequence_mask_quality

from mocap_gym_bench_synthetic import synthetic_results
from mocap_gym_testkit import make_toy_sequence


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 4-frame synthetic recording: background-subtraction masks, exact silhouettes kept."""
    from mocap_gym.body.mesh import load_body
    from mocap_gym.cameras.default import default_rig
    from mocap_gym.datasets.formats.disk import load_sequence
    from mocap_gym.datasets.motion import procedural_motion
    from mocap_gym.datasets.synthetic.recording import record
    from mocap_gym.rendering.gl import GLUnavailableError

    poses = np.array(procedural_motion("walking", load_body("S2"), 4, 60.0, radius_mm=900.0).poses)
    out = tmp_path_factory.mktemp("maskq") / "walk"
    try:
        record(poses, "S2", default_rig(128, 96), seed=5, out=out, images=None)
    except GLUnavailableError as exc:
        pytest.skip(f"no headless GL: {exc}")
    seq = load_sequence(out)
    toy = make_toy_sequence(n_frames=4, size=(96, 72), seed=3)
    register_sequence("maskq_rec", lambda: load_sequence(out))
    register_sequence("maskq_toy", lambda: toy)
    yield seq
    unregister_sequence("maskq_rec")
    unregister_sequence("maskq_toy")


def _specs(frames):
    grid = Grid(
        algorithms=["random"],
        layouts=["28", "39"],
        budgets=[10],
        sequences=["maskq_rec", "maskq_toy"],
        seeds=2,
        frames=frames,
    )
    return grid.runs()


def test_mask_quality_is_per_sequence_over_the_grid_frames(recorded) -> None:
    q = mask_quality_table(_specs(frames=[1, 3]))
    assert list(q.columns) == list(MASK_QUALITY_COLUMNS)
    assert list(q["sequence"]) == ["maskq_rec", "maskq_toy"]  # one row per sequence, not layout
    rec = q.set_index("sequence").loc["maskq_rec"]
    expect = sequence_mask_quality(recorded, frames=range(1, 3))
    assert expect["frames"] == 2 and rec["frames"] == 2
    for key in MASK_QUALITY_COLUMNS[2:]:
        assert rec[key] == pytest.approx(expect[key])
    # background subtraction is not exact, and the worst frame is no better than the mean
    assert rec["iou_mean"] < 1.0 and rec["iou_min"] <= rec["iou_mean"]
    # the window matters: all frames give another mean than frames 1..2 alone
    whole = mask_quality_table(_specs(frames=None)).set_index("sequence").loc["maskq_rec"]
    assert whole["frames"] == 4
    assert whole["iou_mean"] == pytest.approx(sequence_mask_quality(recorded)["iou_mean"])
    # an in-memory sequence keeps no exact silhouettes: its quality is unknown, not 1
    toy = q.set_index("sequence").loc["maskq_toy"]
    assert toy["frames"] == 2 and toy[list(MASK_QUALITY_COLUMNS[2:])].isna().all()


def _deleted_sequence():
    raise OSError("the sequence folder was deleted")


def test_mask_quality_of_a_missing_sequence_names_it() -> None:
    grid = Grid(algorithms=["random"], layouts=["28"], budgets=[10], sequences=["maskq_gone"])
    register_sequence("maskq_gone", _deleted_sequence)
    try:
        with pytest.raises(ValueError, match=r"maskq_gone.*cannot be loaded.*deleted"):
            mask_quality_table(grid.runs())
    finally:
        unregister_sequence("maskq_gone")


def test_report_section_and_table_say_n_a(tmp_path: Path) -> None:
    df = synthetic_results(budgets=(500,), sequences=("S1_walking",))
    quality = pd.DataFrame(
        {
            "sequence": ["S1_walking", "S2_real"],
            "frames": [20, 20],
            **{c: [0.8125, np.nan] for c in MASK_QUALITY_COLUMNS[2:]},
        }
    )
    md = write_report(df, tmp_path, mask_quality=quality).read_text(encoding="utf-8")
    assert "## Mask quality" in md
    section = md.split("## Mask quality")[1].split("\n## ")[0]
    (real,) = [ln for ln in section.splitlines() if ln.startswith("| S2_real |")]
    assert real.count("n/a") == 6
    (synth,) = [ln for ln in section.splitlines() if ln.startswith("| S1_walking |")]
    assert synth.count("0.8125") == 6
    csv = (tmp_path / "tables" / "mask_quality.csv").read_text(encoding="utf-8").splitlines()
    assert csv[0] == ",".join(MASK_QUALITY_COLUMNS)
    assert csv[2] == "S2_real,20," + ",".join(["n/a"] * 6)
    back = pd.read_csv(tmp_path / "tables" / "mask_quality.csv")  # n/a reads back as NaN
    assert back.loc[1, MASK_QUALITY_COLUMNS[2:]].isna().all()
    # without it, no section
    md = write_report(df, tmp_path / "none").read_text(encoding="utf-8")
    assert "## Mask quality" not in md
