"""Malformed files give a ValueError naming the file and field, what was expected and what came.

Each class of bad input is a property test: start from a valid file, corrupt one field with a
value drawn from a strategy of bad values, and check the reader refuses it by name (never a
traceback from deep inside numpy, never silent acceptance).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mocap_gym.body.mesh import load_body
from mocap_gym.cameras import Camera, CameraRig, default_rig, load_humaneva_cal, save_humaneva_cal
from mocap_gym.cameras.rig import CAMERA_FIELDS
from mocap_gym.datasets.cli import load_poses
from mocap_gym.datasets.formats.humaneva import read_mocap, read_ofs
from mocap_gym.datasets.motion.asf_amc import parse_amc, parse_asf
from mocap_gym.datasets.motion.bvh import parse_bvh, write_bvh

SETTINGS = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

#: JSON values that are not a finite real number.
NOT_A_NUMBER = st.sampled_from(
    [True, False, None, "1.0", "abc", float("nan"), float("inf"), float("-inf"), [], {}]
)


# ----------------------------------------------------------------------------- rig JSON
def _rig_dict() -> dict:
    return default_rig().to_dict()


def _corrupt_number(value, bad, index: int):
    """``value`` (a number, a list or a list of lists) with one number replaced by ``bad``."""
    if not isinstance(value, list):
        return bad
    out = json.loads(json.dumps(value))
    row = out[index % len(out)] if isinstance(out[0], list) else out
    row[index % len(row)] = bad
    return out


@SETTINGS
@given(
    cam=st.integers(0, 3),
    field=st.sampled_from(["fc", "cc", "alpha_c", "kc", "R", "T", "width", "height"]),
    bad=NOT_A_NUMBER,
    index=st.integers(0, 8),
)
def test_rig_json_any_bad_number_is_named(tmp_path, cam, field, bad, index):
    data = _rig_dict()
    rec = data["cameras"][cam]
    rec[field] = _corrupt_number(rec[field], bad, index)
    p = tmp_path / "rig.json"
    p.write_text(json.dumps(data))
    name = rec["name"]
    with pytest.raises(ValueError, match=rf"rig\.json: camera {cam} \('{name}'\).*'{field}'"):
        CameraRig.load(p)


@SETTINGS
@given(
    field=st.sampled_from(["width", "height", "fc"]),
    bad=st.sampled_from([0, -1, -640, 0.0, -1e-9]),
)
def test_rig_json_non_positive_sizes_and_focals(tmp_path, field, bad):
    data = _rig_dict()
    rec = data["cameras"][1]
    rec[field] = [bad, 500.0] if field == "fc" else bad
    p = tmp_path / "rig.json"
    p.write_text(json.dumps(data))
    with pytest.raises(
        ValueError, match=rf"camera 1 \('BW2'\).*'{field}' must be (a )?(positive|an integer)"
    ):
        CameraRig.load(p)


@SETTINGS
@given(field=st.sampled_from(CAMERA_FIELDS), extra=st.sampled_from(["Fc", "k3", "notes", "t"]))
def test_rig_json_missing_and_extra_keys(tmp_path, field, extra):
    data = _rig_dict()
    del data["cameras"][2][field]
    p = tmp_path / "rig.json"
    p.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=rf"camera 2.*missing field\(s\) \['{field}'\]"):
        CameraRig.load(p)
    data = _rig_dict()
    data["cameras"][0][extra] = 1.0
    p.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=rf"camera 0 \('BW1'\): unknown field\(s\) \['{extra}'\]"):
        CameraRig.load(p)


def test_rig_json_header_and_repeated_keys(tmp_path):
    p = tmp_path / "rig.json"
    for key, bad in [("version", True), ("version", 1.0), ("version", 2), ("units", "m")]:
        data = _rig_dict()
        data[key] = bad
        p.write_text(json.dumps(data))
        with pytest.raises(ValueError, match=rf"rig\.json: field '{key}' must be"):
            CameraRig.load(p)
    text = default_rig().to_json().replace('"alpha_c": 0.0,', '"alpha_c": 0.0, "alpha_c": 0.5,', 1)
    p.write_text(text)
    with pytest.raises(ValueError, match=r"rig\.json: key 'alpha_c' appears twice"):
        CameraRig.load(p)
    p.write_bytes(b'{"format": "\xff"}')
    with pytest.raises(ValueError, match=r"rig\.json: not UTF-8"):
        CameraRig.load(p)


# ----------------------------------------------------------------------------- OpenCV, .cal
_K = np.array([[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]])
_OPENCV_GOOD = {"K": _K, "dist": np.zeros(5), "R": np.zeros(3), "t": np.array([0.0, 0.0, 3000.0])}


@SETTINGS
@given(
    arg=st.sampled_from(list(_OPENCV_GOOD)),
    kind=st.sampled_from(["complex", "bool", "str", "nan", "inf"]),
    index=st.integers(0, 8),
)
def test_opencv_calibration_refuses_non_real_values(arg, kind, index):
    args = {k: v.copy() for k, v in _OPENCV_GOOD.items()}
    a = args[arg]
    if kind == "complex":
        a = a.astype(complex)
        a.flat[index % a.size] += 1j
    elif kind == "bool":
        a = a != 0
    elif kind == "str":
        a = a.astype(str)
    else:
        a.flat[index % a.size] = np.nan if kind == "nan" else np.inf
    args[arg] = a
    with pytest.raises(ValueError, match=r"from_opencv\)"):
        Camera.from_opencv(args["K"], args["dist"], args["R"], args["t"], 640, 480, "cv")


@SETTINGS
@given(
    index=st.integers(0, 21),
    bad=st.sampled_from(["nan", "inf", "-inf", "True", "1+2j", "0x10", "e"]),
)
def test_humaneva_cal_refuses_bad_numbers(tmp_path, index, bad):
    p = tmp_path / "BW1.cal"
    save_humaneva_cal(default_rig()[0], p)
    tokens = p.read_text().split()
    tokens[index] = bad
    p.write_text("\n".join(tokens))
    with pytest.raises(ValueError, match=r"BW1\.cal: "):
        load_humaneva_cal(p)


# ----------------------------------------------------------------------------- BVH
@pytest.fixture(scope="module")
def bvh_text(tmp_path_factory) -> str:
    body = load_body("model")
    poses = np.repeat(body.rest_pose()[None], 3, axis=0)
    p = write_bvh(tmp_path_factory.mktemp("bvh") / "a.bvh", poses, body.skeleton, 60.0)
    return p.read_text()


_BAD_FLOATS = st.sampled_from(["nan", "NaN", "inf", "-inf", "1e999", "x", "1,0", "True", "0x1p3"])


@SETTINGS
@given(
    which=st.sampled_from(["OFFSET", "frame", "Frame Time:"]),
    k=st.integers(0, 200),
    bad=_BAD_FLOATS,
)
def test_bvh_refuses_bad_numbers_with_line(bvh_text, which, k, bad):
    lines = bvh_text.splitlines()
    if which == "frame":
        i = len(lines) - 1 - k % 3
        toks = lines[i].split()
        toks[k % len(toks)] = bad
    else:
        idx = [j for j, ln in enumerate(lines) if ln.strip().startswith(which)]
        i = idx[k % len(idx)]
        toks = lines[i].split()
        toks[-1 - k % (1 if which == "Frame Time:" else 3)] = bad
    lines[i] = " ".join(toks)
    with pytest.raises(ValueError, match=rf"^a\.bvh:{i + 1}: "):
        parse_bvh("\n".join(lines), "a.bvh")


def test_bvh_refuses_repeated_joints_and_channels(bvh_text):
    text = bvh_text.replace("JOINT LElbow", "JOINT LShoulder", 1)
    with pytest.raises(ValueError, match=r"joint name 'LShoulder' appears twice"):
        parse_bvh(text, "a.bvh")
    text = bvh_text.replace(
        "CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Zrotation Xrotation", 1
    )
    with pytest.raises(ValueError, match=r"CHANNELS lists \['Zrotation'\] more than once"):
        parse_bvh(text, "a.bvh")


# ----------------------------------------------------------------------------- ASF / AMC
_ASF = """:version 1.10
:name test
:units
  mass 1.0
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name lfemur
     direction 0 -1 0
     length 10
     axis 0 0 90  XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-70.0 70.0)
  end
  begin
     id 2
     name ltibia
     direction 0 -1 0
     length 8
     axis 0 0 0 XYZ
    dof rx
    limits (-10.0 170.0)
  end
:hierarchy
  begin
    root lfemur
    lfemur ltibia
  end
"""
_AMC = """:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
lfemur 0 0 0
ltibia 0
2
root 1 2 3 0 0 90
lfemur 90 0 0
ltibia 90
"""
_ASF_FIELDS = ["length 0.45", "angle deg", "order TX TY TZ RX RY RZ", "axis XYZ", "position 0 0 0",
               "orientation 0 0 0", "name lfemur", "direction 0 -1 0", "length 10",
               "axis 0 0 90  XYZ", "dof rx ry rz"]  # fmt: skip


def _line_of(text: str, needle: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), 1) if ln.strip() == needle.strip())


def test_valid_asf_amc_parses():
    asf = parse_asf(_ASF, "t.asf")
    vals = parse_amc(_AMC, asf, "t.amc")
    assert vals["lfemur"].shape == (2, 3)


@SETTINGS
@given(field=st.sampled_from(_ASF_FIELDS))
def test_asf_field_without_value_is_named(field):
    key = field.split()[0]
    text = _ASF.replace(field, key, 1)
    with pytest.raises(ValueError, match=rf"^t\.asf:{_line_of(_ASF, field)}: "):
        parse_asf(text, "t.asf")


@SETTINGS
@given(
    field=st.sampled_from(
        ["length 0.45", "position 0 0 0", "direction 0 -1 0", "length 10", "axis 0 0 90  XYZ"]
    ),
    bad=_BAD_FLOATS,
)
def test_asf_bad_number_is_named(field, bad):
    toks = field.split()
    toks[1] = bad
    text = _ASF.replace(field, " ".join(toks), 1)
    with pytest.raises(ValueError, match=rf"^t\.asf:{_line_of(_ASF, field)}: "):
        parse_asf(text, "t.asf")


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("axis XYZ", "axis XYQ", "permutation of XYZ"),
        ("axis 0 0 90  XYZ", "axis 0 0 90  XXZ", "permutation of XYZ"),
        ("order TX TY TZ RX RY RZ", "order TX TY TZ RX RY RX", r"\['RX'\] listed more than once"),
        ("order TX TY TZ RX RY RZ", "order TX TY TZ RX RY QZ", r"unknown \['QZ'\]"),
        ("dof rx ry rz", "dof rx ry rq", r"unknown \['rq'\]"),
        ("direction 0 -1 0", "direction 0 0 0", "non-zero vector"),
        ("length 10", "length -10", "length must be >= 0"),
        ("length 0.45", "length 0", "length unit must be positive"),
        ("name ltibia", "name lfemur", "bone 'lfemur' is defined twice"),
        ("lfemur ltibia", "lfemur ltibia\n    root ltibia", "already has the parent 'lfemur'"),
        ("     length 8\n", "     length 8\n     length 9\n", "bone field 'length' given twice"),
    ],
)
def test_asf_impossible_values(old, new, message):
    assert old in _ASF
    with pytest.raises(ValueError, match=message):
        parse_asf(_ASF.replace(old, new, 1), "t.asf")


@SETTINGS
@given(
    frame=st.integers(0, 1),
    bone=st.sampled_from(["root", "lfemur", "ltibia"]),
    how=st.sampled_from(["drop", "repeat", "nan", "inf"]),
)
def test_amc_bone_lines_must_be_complete_and_once(frame, bone, how):
    asf = parse_asf(_ASF, "t.asf")
    lines = _AMC.splitlines()
    i = [k for k, ln in enumerate(lines) if ln.startswith(bone + " ")][frame]
    if how == "drop":
        del lines[i]
        message = rf"frame {frame + 1} lacks bone\(s\) \['{bone}'\]"
    elif how == "repeat":
        lines.insert(i + 1, lines[i])
        message = rf"t\.amc:{i + 2}: bone '{bone}' appears twice in frame {frame + 1}"
    else:
        toks = lines[i].split()
        toks[1] = how
        lines[i] = " ".join(toks)
        message = rf"t\.amc:{i + 1}: {bone}: expected finite numbers"
    with pytest.raises(ValueError, match=message):
        parse_amc("\n".join(lines) + "\n", asf, "t.amc")


# ----------------------------------------------------------------------------- pose files
@SETTINGS
@given(
    kind=st.sampled_from(["nan", "inf", "complex", "bool", "str"]),
    row=st.integers(0, 3),
    col=st.integers(0, 50),
)
def test_npy_pose_files_refuse_non_real_values(tmp_path, kind, row, col):
    poses = np.zeros((4, 51))
    if kind in ("nan", "inf"):
        poses[row, col] = np.nan if kind == "nan" else np.inf
    elif kind == "complex":
        poses = poses.astype(complex)
        poses[row, col] = 1j
    elif kind == "bool":
        poses = poses != 0
    else:
        poses = poses.astype(str)
    p = tmp_path / "poses.npy"
    np.save(p, poses)
    with pytest.raises(ValueError, match=r"poses\.npy: "):
        load_poses(p)


@SETTINGS
@given(
    bad=st.sampled_from(["nan", "inf", "-inf", "True", "1+2j", "", "x"]),
    row=st.integers(0, 2),
    col=st.integers(0, 50),
)
def test_csv_pose_files_refuse_non_real_values(tmp_path, bad, row, col):
    cells = [["0.0"] * 51 for _ in range(3)]
    cells[row][col] = bad
    p = tmp_path / "poses.csv"
    p.write_text("\n".join(",".join(r) for r in cells) + "\n")
    with pytest.raises(ValueError, match=r"poses\.csv: "):
        load_poses(p)


# ----------------------------------------------------------------------------- HumanEva files
@SETTINGS
@given(index=st.integers(0, 2), bad=st.sampled_from(["nan", "inf", "-inf", "x", "1+1j"]))
def test_ofs_refuses_non_finite(tmp_path, index, bad):
    tokens = ["1", "1", "2"]
    tokens[index] = bad
    p = tmp_path / "Walking_1_(C1).ofs"
    p.write_text(" ".join(tokens))
    with pytest.raises(ValueError, match=r"\(C1\)\.ofs: "):
        read_ofs(p)


@SETTINGS
@given(
    key=st.sampled_from(["rate", "valid", "joints"]),
    bad=st.sampled_from(["nan", "zero", "negative", "complex", "half", "string"]),
)
def test_humaneva_mat_refuses_bad_values(tmp_path, key, bad):
    import scipy.io

    t = 4
    good = {"joints": np.zeros((t, 15, 3)) + 100.0, "valid": np.ones(t, bool), "rate": 120.0}
    value = np.asarray(good[key], dtype=float)
    value = {
        "nan": np.full_like(value, np.nan) if key != "joints" else np.where(value > 0, np.inf, 0),
        "zero": value * 0 if key == "rate" else value + 0.5,
        "negative": -value - 1,
        "complex": value + 1j,
        "half": value * 0.5 if key == "valid" else "fast",
        "string": "fast",
    }[bad]
    if key == "joints" and bad in ("zero", "negative", "half"):
        return  # any real coordinate is a valid joint position
    p = tmp_path / "Walking_1.mat"
    scipy.io.savemat(p, good | {key: value})
    with pytest.raises(ValueError, match=r"Walking_1\.mat: '(rate|valid|joints)'"):
        read_mocap(p)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"fps": True}, r"fps \(Hz\) must be numeric .*bool"),
        ({"fps": 0}, r"fps \(Hz\) must be positive"),
        ({"fps": float("nan")}, r"fps \(Hz\) must be finite"),
        ({"fps": 60, "subject": None}, "subject must be a string"),
        ({"fps": 60, "name": 3}, "name must be a string"),
        ({"fps": 60, "metadata": [1]}, "metadata must be a dict"),
    ],
)
def test_sequence_writer_refuses_what_the_reader_would(tmp_path, kwargs, message):
    from mocap_gym.datasets.formats.disk import SequenceWriter

    with pytest.raises(ValueError, match=message):
        SequenceWriter(tmp_path / "w", default_rig(40, 30), **kwargs)
    assert not (tmp_path / "w.partial").exists()


def test_asf_amc_files_that_are_not_text(tmp_path):
    from mocap_gym.datasets.motion.asf_amc import read_asf, read_asf_amc

    (tmp_path / "t.asf").write_bytes(b":units\n length \xff\xfe\n")
    with pytest.raises(ValueError, match=r"t\.asf: not a UTF-8"):
        read_asf(tmp_path / "t.asf")
    (tmp_path / "t.asf").write_text(_ASF)
    (tmp_path / "t.amc").write_bytes(_AMC.encode() + b"\xff")
    with pytest.raises(ValueError, match=r"t\.amc: not a UTF-8"):
        read_asf_amc(tmp_path / "t.asf", tmp_path / "t.amc")
    (tmp_path / "t.amc").write_text(_AMC)
    for fps in (0, -120, float("nan"), True):
        with pytest.raises(ValueError, match=r"read_asf_amc: fps \(Hz\)"):
            read_asf_amc(tmp_path / "t.asf", tmp_path / "t.amc", fps=fps)


# ----------------------------------------------------------------------------- C3D, TRC
@pytest.fixture(scope="module")
def c3d_bytes(tmp_path_factory) -> bytes:
    from mocap_gym.datasets.formats.c3d import write_c3d

    rng = np.random.default_rng(1)
    p = tmp_path_factory.mktemp("c3d") / "a.c3d"
    write_c3d(p, rng.uniform(-1000, 1000, (5, 3, 3)), ["A", "B", "C"], 100.0)
    return p.read_bytes()


@SETTINGS
@given(cut=st.integers(1, 200))
def test_c3d_truncated_anywhere_is_named(tmp_path, c3d_bytes, cut):
    from mocap_gym.datasets.formats.c3d import read_c3d

    p = tmp_path / "cut.c3d"
    p.write_bytes(c3d_bytes[: len(c3d_bytes) - 512 - cut])  # into the point data
    with pytest.raises(ValueError, match=r"cut\.c3d: not a readable C3D file"):
        read_c3d(p)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(edits=st.lists(st.tuples(st.integers(0, 1023), st.integers(0, 255)), min_size=1, max_size=4))
def test_c3d_damaged_header_or_parameters_read_or_raise_value_error(tmp_path, c3d_bytes, edits):
    """Damaged bytes in the header or parameter section: a result or a ValueError, nothing else."""
    from mocap_gym.datasets.formats.c3d import read_c3d

    b = bytearray(c3d_bytes)
    for i, v in edits:
        b[i] = v
    p = tmp_path / "damaged.c3d"
    p.write_bytes(bytes(b))
    try:
        c = read_c3d(p)
    except ValueError as exc:
        message = str(exc)
    else:
        message = None
        assert c.points.ndim == 3 and c.points.shape[2] == 3
    assert message is None or message.startswith(str(p))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda ls: ls.__setitem__(0, "Nothing"), r"x\.trc:1: not a TRC file"),
        (lambda ls: ls.__setitem__(2, ls[2].replace("60.0", "nan", 1)), r"x\.trc:3: .*DataRate"),
        (
            lambda ls: ls.__setitem__(2, ls[2].replace("\t15\t", "\t14\t", 1)),
            r"x\.trc:4: 15 marker names, NumMarkers says 14",
        ),
        (lambda ls: ls.pop(), r"x\.trc: 1 data rows, NumFrames says 2"),
        (
            lambda ls: ls.__setitem__(7, ls[7].replace("1.000000", "abc", 1)),
            r"x\.trc: data row 2: ",
        ),
        (lambda ls: ls.__setitem__(6, ls[6] + "\t1.0\t2.0"), r"x\.trc: data row 1 has 49 columns"),
    ],
)
def test_trc_reader_names_bad_lines(tmp_path, edit, message):
    from mocap_gym.tracking.export import export_trc, read_trc

    p = export_trc(tmp_path / "x.trc", np.ones((2, 15, 3)), 60.0)
    lines = p.read_text().splitlines()
    edit(lines)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=message):
        read_trc(p)


# ----------------------------------------------------------------------------- truncated files
@SETTINGS
@given(data=st.data())
def test_bvh_cut_anywhere_is_refused(bvh_text, data):
    """Every proper prefix of a whole BVH is refused, a cut inside the last number included
    (it keeps the count of values but not their digits)."""
    last = bvh_text.rstrip("\n").rfind("\n") + 1  # start of the last frame line
    cut = data.draw(
        st.one_of(st.integers(1, len(bvh_text) - 1), st.integers(last, len(bvh_text) - 1))
    )
    with pytest.raises(ValueError, match=r"^a\.bvh:\d+: "):
        parse_bvh(bvh_text[:cut], "a.bvh")


@SETTINGS
@given(rows=st.integers(0, 3), cut=st.floats(0, 1, exclude_max=True))
def test_npy_pose_files_cut_or_empty_are_refused(tmp_path, rows, cut):
    """An empty, cut or zero-pose .npy gives a ValueError naming the file (`data show` then
    says so in one line: tests/test_data_cli.py)."""

    p = tmp_path / "poses.npy"
    np.save(p, np.zeros((rows, 51)))
    whole = p.read_bytes()
    if rows:
        p.write_bytes(whole[: int(cut * len(whole))])
    with pytest.raises(ValueError, match=r"poses\.npy: "):
        load_poses(p)


@SETTINGS
@given(cut=st.integers(1, len(_AMC) - 1))
def test_amc_cut_anywhere_is_refused(cut):
    """A prefix of an AMC cut inside a line is refused: the cut line lacks values or its line
    break (a cut inside the last number keeps the count of values). (A cut at a line break
    between frames leaves a whole AMC of fewer frames: the format gives no frame count.)"""
    asf = parse_asf(_ASF, "t.asf")
    if _AMC[cut - 1] == "\n" and _AMC[cut:].startswith("2\n"):
        return
    with pytest.raises(ValueError, match=r"^t\.amc"):
        parse_amc(_AMC[:cut], asf, "t.amc")
