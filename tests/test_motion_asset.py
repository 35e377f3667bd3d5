"""The shipped real-motion asset (CMU clips retargeted onto S1–S3) and the window criterion."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocap_gym.datasets.motion import cmu_asset
from mocap_gym.datasets.motion.windows import (
    energy_windows,
    motion_energy,
    next_window,
    window_scores,
)

MOTIONS = Path(
    os.environ.get("MOCAP_GYM_MOTIONS")
    or Path(__file__).resolve().parents[2] / "shared" / "motions"
)
needs_motions = pytest.mark.skipif(
    not all((MOTIONS / f).is_file() for f in cmu_asset.CLIPS),
    reason=f"CMU clips not found in {MOTIONS}",
)


def test_the_asset_holds_every_subject_and_clip():
    meta = cmu_asset.asset_meta()
    assert meta["fps"] == 60.0 and meta["asset_version"] == cmu_asset.ASSET_VERSION
    # four clips: 143_25 gestures in version 4, 111_37 still in versions 2 and 3
    assert sorted(meta["clips"]) == ["07_01.bvh", "111_37.bvh", "143_25.bvh", "80_10.bvh"]
    for clip in cmu_asset.CLIPS:
        assert len(meta["clips"][clip]["sha256"]) == 64
        lengths = set()
        for subject in cmu_asset.SUBJECTS:
            poses = cmu_asset.load_cmu_motion(subject, clip)
            assert poses.dtype == np.float64 and poses.shape[1] == 51
            assert np.isfinite(poses).all()
            lengths.add(len(poses))
        assert len(lengths) == 1  # one clip, resampled alike for every subject
    # the retargeting is per subject: different builds give different root heights
    z = [cmu_asset.load_cmu_motion(s, "07_01.bvh")[:, 2].mean() for s in cmu_asset.SUBJECTS]
    assert len(set(np.round(z, 1))) == 3
    with pytest.raises(ValueError, match="subjects are"):
        cmu_asset.load_cmu_motion("S4", "07_01.bvh")
    with pytest.raises(ValueError, match=r"clips \['07_01.bvh'"):
        cmu_asset.load_cmu_motion("S1", "walking")


def test_the_asset_is_listed_as_package_data():
    text = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    assert "datasets/motion/assets/*.npz" in text


@pytest.mark.parametrize("damage", ["missing", "not a zip", "wrong shape", "meta a list"])
def test_a_missing_or_damaged_asset_says_how_to_rebuild_it(tmp_path, monkeypatch, damage):
    path = tmp_path / "cmu_motion.npz"
    if damage == "not a zip":
        path.write_bytes(b"garbage")
    elif damage == "wrong shape":
        arrays = {k: np.zeros((5, 50), np.float32) for k in ("S1_walking",)}
        arrays["meta"] = np.array('{"asset_version": 1}')
        cmu_asset.save(arrays, path)
    elif damage == "meta a list":
        cmu_asset.save({"meta": np.array("[1, 2]")}, path)
    monkeypatch.setattr(cmu_asset, "asset_path", lambda: path)
    error = FileNotFoundError if damage == "missing" else ValueError
    with pytest.raises(error, match=r"python -m mocap_gym\.datasets\.motion\.cmu_asset"):
        cmu_asset.load_cmu_motion("S1", "07_01.bvh")


def test_an_asset_of_other_clips_says_how_to_rebuild_it(tmp_path, monkeypatch):
    """An asset built from another set of clips (the three of version 3, keyed by action, as
    it shipped before) is refused with the command that rebuilds it, whatever it holds."""
    path = tmp_path / "cmu_motion.npz"
    old = {"walking": "07_01.bvh", "gesturing": "111_37.bvh", "boxing": "80_10.bvh"}
    arrays = {f"{s}_{a}": np.zeros((5, 51), np.float32) for s in cmu_asset.SUBJECTS for a in old}
    meta = {"asset_version": 1, "clips": {a: {"file": f} for a, f in old.items()}}
    arrays["meta"] = np.array(json.dumps(meta))
    cmu_asset.save(arrays, path)
    monkeypatch.setattr(cmu_asset, "asset_path", lambda: path)
    with pytest.raises(ValueError, match="built from the clips boxing, gesturing, walking") as e:
        cmu_asset.load_cmu_motion("S1", "07_01.bvh")
    assert "python -m mocap_gym.datasets.motion.cmu_asset" in str(e.value)
    assert "143_25.bvh" in str(e.value)


def test_saving_is_deterministic(tmp_path):
    arrays = {"b": np.arange(6, dtype=np.float32).reshape(2, 3), "a": np.array("x")}
    cmu_asset.save(arrays, tmp_path / "1.npz")
    cmu_asset.save(dict(reversed(list(arrays.items()))), tmp_path / "2.npz")
    assert (tmp_path / "1.npz").read_bytes() == (tmp_path / "2.npz").read_bytes()


@needs_motions
def test_the_asset_rebuilds_identically_from_the_clips(tmp_path):
    from mocap_gym.datasets.motion.cmu_asset import main

    out = tmp_path / "rebuilt.npz"
    main([str(MOTIONS), "--out", str(out)])
    with np.load(out) as new, np.load(cmu_asset.asset_path()) as old:
        assert sorted(new.files) == sorted(old.files)
        for k in new.files:
            if k == "meta":
                assert str(new[k]) == str(old[k])
            else:  # float32 arrays: equal up to the last bits of the platform's math library
                # (about 4 ULP, rtol 5e-7), and within 1e-9 (mm / rad) where a value is about 0:
                # there another CPU gave 1.7e-33 for 1.2e-15, over 1e9 ULP apart
                np.testing.assert_allclose(new[k], old[k], rtol=5e-7, atol=1e-9)


def test_the_builder_refuses_a_folder_without_the_clips(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        cmu_asset.main([str(tmp_path)])
    assert info.value.code == 2
    assert "07_01.bvh" in capsys.readouterr().err


# ----------------------------------------------------------------------------------- windows
def test_motion_energy_is_mean_squared_joint_speed():
    x = np.zeros((3, 2, 3))
    x[1, 0] = [3.0, 4.0, 0.0]  # joint 0 moves 5 mm, then back
    np.testing.assert_allclose(motion_energy(x), [12.5, 12.5])
    with pytest.raises(ValueError, match="joints must be"):
        motion_energy(np.zeros((1, 2, 3)))


def test_one_burst_of_action_is_shared():
    e = np.full(99, 0.1)
    e[40:60] = 5.0  # one burst: every window of 20 frames away from it is weak
    first = next_window(e, 20, [], min_share=0.8)
    assert next_window(e, 20, [first], min_share=0.8) - first in range(-9, 10)
    assert abs(next_window(e, 20, [first]) - first) >= 10  # min_share 0: kept away
    with pytest.raises(ValueError, match="min_share"):
        next_window(e, 20, [], min_share=2.0)


def test_the_most_energetic_window_is_found():
    e = np.zeros(99)
    e[60:70] = 1.0  # a burst of motion
    (s,) = energy_windows(e, 20, 1)
    assert s <= 60 and s + 19 >= 70  # the window covers the whole burst
    with pytest.raises(ValueError, match="clip's length"):
        energy_windows(e, 101, 1)
    with pytest.raises(ValueError, match="k must be"):
        energy_windows(e, 10, 0)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(0, 100), min_size=5, max_size=80),
    st.integers(2, 40),
    st.integers(1, 4),
)
def test_windows_are_in_range_and_spread(energy, n, k):
    e = np.array(energy)
    T = len(e) + 1
    if n > T:
        return
    starts = energy_windows(e, n, k)
    assert len(starts) == k and all(0 <= s <= T - n for s in starts)
    scores = window_scores(e, n)
    assert scores[starts[0]] == scores.max()
    # the second window keeps n/2 away from the first whenever the clip has room for it
    room = [s for s in range(T - n + 1) if abs(s - starts[0]) >= n // 2]
    if k >= 2 and room:
        assert abs(starts[1] - starts[0]) >= n // 2
    assert next_window(e, n, []) == starts[0]
