"""Malformed sequence folders (meta.json, ground_truth.npz) give a ValueError naming the file and
field, what was expected and what came (the property tests of ``test_bad_files.py``, for the
on-disk sequence format of ``docs/format.md``)."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mocap_gym.cameras import default_rig
from mocap_gym.datasets.formats.disk import load_sequence, save_sequence
from mocap_gym.datasets.sequence import ArraySequence

SETTINGS = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

#: JSON values that are not a finite real number.
NOT_A_NUMBER = st.sampled_from(
    [True, False, None, "1.0", "abc", float("nan"), float("inf"), float("-inf"), [], {}]
)


# ----------------------------------------------------------------------------- sequence folders
@pytest.fixture(scope="module")
def sequence_dir(tmp_path_factory):
    rng = np.random.default_rng(0)
    rig = default_rig(40, 30)
    markers = rng.normal(0, 500, (3, 15, 3))
    markers[1, 4] = np.nan  # frame 1 unknown, hence invalid
    seq = ArraySequence(
        "tiny", rig, rng.random((3, 4, 30, 40)) > 0.5, markers, fps=60.0,
        poses=rng.normal(0, 0.3, (3, 51)),
    )  # fmt: skip
    return save_sequence(seq, tmp_path_factory.mktemp("seq") / "s")


def _copy(src, tmp_path):
    dst = tmp_path / f"copy{len(list(tmp_path.iterdir()))}"
    shutil.copytree(src, dst)
    return dst


#: Per field of meta.json, values that are wrong for it.
_BAD_META = {
    "fps": [0, -60.0, float("nan"), float("inf"), True, "60", None, [60]],
    "image_size": [[40, 0], [40.0, 30.0], [40], "40x30", None, [True, 30], [-40, 30]],
    "cameras": [["BW1", "BW1", "BW3", "BW4"], [], "BW1", [1, 2, 3, 4], None, ["", "BW2"]],
    "n_frames": [0, -3, 3.0, True, "3", None],
    "name": [7, None, ["a"]],
    "subject": [7, None],
    "units": ["m", 1000, None],
    "has_poses": [1, "true", None],
    "metadata": [[], "x", 7],
    "masks": [[], "png", 7, {"storage": "gif"}],
    "version": [0, 1.5, True, "1", None],
}


@SETTINGS
@given(data=st.data(), key=st.sampled_from(sorted(_BAD_META)))
def test_sequence_meta_bad_fields_are_named(tmp_path, sequence_dir, data, key):
    bad = data.draw(st.sampled_from(_BAD_META[key]))
    d = _copy(sequence_dir, tmp_path)
    meta = json.loads((d / "meta.json").read_text())
    meta[key] = bad
    (d / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=rf"meta\.json: .*'?{key}'?"):
        load_sequence(d)


def _rewrite_gt(d, **changes):
    with np.load(d / "ground_truth.npz") as z:
        gt = {k: z[k] for k in z.files}
    gt.update(changes)
    gt = {k: v for k, v in gt.items() if v is not None}
    np.savez(d / "ground_truth.npz", **gt)
    return gt


@SETTINGS
@given(
    array=st.sampled_from(["markers", "poses", "initial_pose"]),
    kind=st.sampled_from(["nan", "inf", "complex", "bool"]),
    index=st.integers(0, 200),
)
def test_ground_truth_bad_values_are_named(tmp_path, sequence_dir, array, kind, index):
    d = _copy(sequence_dir, tmp_path)
    with np.load(d / "ground_truth.npz") as z:
        a = z[array].copy()
        valid = z["valid"]
    if kind == "nan":
        # NaN is allowed (unknown) in an invalid frame only: put it in a valid one
        if array == "initial_pose":
            a[index % a.size] = np.nan
        else:
            a[[0, 2][index % 2]].flat[index % a[0].size] = np.nan
            assert valid[[0, 2][index % 2]]
    elif kind == "inf":
        a.flat[index % a.size] = np.inf
    elif kind == "complex":
        a = a.astype(complex)
    else:
        a = a != 0
    _rewrite_gt(d, **{array: a})
    with pytest.raises(ValueError, match=rf"ground_truth\.npz: '{array}'"):
        load_sequence(d)


def test_ground_truth_valid_must_be_bool_and_nan_is_fine_when_flagged(tmp_path, sequence_dir):
    d = _copy(sequence_dir, tmp_path)
    _rewrite_gt(d, valid=np.array([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match=r"'valid' must be a bool array, got dtype float64"):
        load_sequence(d)
    d = _copy(sequence_dir, tmp_path)
    gt = _rewrite_gt(d, valid=np.array([True, True, True]))
    assert np.isnan(gt["markers"][1]).any()
    with pytest.raises(
        ValueError, match=r"'markers' hold NaN in frame 1, which 'valid' marks valid"
    ):
        load_sequence(d)
    d = _copy(sequence_dir, tmp_path)
    _rewrite_gt(d, poses=None)
    with pytest.raises(ValueError, match=r"'has_poses' is True but the file lacks 'poses'"):
        load_sequence(d)
    seq = load_sequence(sequence_dir)  # the untouched folder: NaN in invalid frame 1 is fine
    assert not seq.valid[1] and np.isnan(seq.markers[1]).any()


def test_sequence_meta_repeated_key(tmp_path, sequence_dir):
    d = _copy(sequence_dir, tmp_path)
    text = (d / "meta.json").read_text()
    (d / "meta.json").write_text(re.sub(r'"fps": ([0-9.]+)', r'"fps": \1, "fps": 0', text, count=1))
    with pytest.raises(ValueError, match=r"meta\.json: key 'fps' appears twice"):
        load_sequence(d)
