"""Pose2Sim ``Calib.toml`` and EasyMocap ``intri.yml``/``extri.yml`` rigs: import, export, units."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocap_gym.cameras import (
    Camera,
    CameraRig,
    default_rig,
    load_easymocap,
    load_pose2sim_calib,
    save_easymocap,
    save_pose2sim_calib,
)


def _points(n: int = 64) -> np.ndarray:
    """World points (n, 3) mm inside the default rig's capture volume."""
    rng = np.random.default_rng(3)
    return rng.uniform([-700, -700, 0], [700, 700, 1800], (n, 3))


def _skewed_rig() -> CameraRig:
    """The default rig with a non-zero k3 and skew on one camera (exercises both fields)."""
    rig = default_rig()
    cams = list(rig)
    cams[1] = cams[1].replace(kc=[-0.2, 0.05, 1e-3, -2e-3, 0.01], alpha_c=1e-3)
    return CameraRig(tuple(cams))


# A Pose2Sim file as Pose2Sim writes it (floats for the size, 4 distortion coefficients,
# metres, a [metadata] table); the camera is a look_at camera whose projection we know.
_CAM = Camera.look_at(
    [3000.0, -2500.0, 1500.0], [0.0, 0.0, 900.0], name="cam_01", width=1920, height=1080,
    fc=[1500.0, 1490.0], cc=[959.5, 541.0], kc=[-0.1, 0.02, 1e-4, -2e-4, 0.0],
)  # fmt: skip


def _pose2sim_text(cam: Camera, **override: str) -> str:
    K, dist, rvec, tvec = cam.to_opencv()
    fields = {
        "name": f'"{cam.name}"',
        "size": f"[ {float(cam.width)}, {float(cam.height)}]",
        "matrix": str(K.tolist()),
        "distortions": str(dist[:4].tolist()),
        "rotation": str(rvec.tolist()),
        "translation": str((tvec / 1000.0).tolist()),
        "fisheye": "false",
    }
    fields.update(override)
    body = "".join(f"{k} = {v}\n" for k, v in fields.items() if v is not None)
    return f"[cam_01]\n{body}\n[metadata]\nadjusted = false\nerror = 0.0\n"


def test_pose2sim_hand_made_file_projects_like_the_camera(tmp_path):
    p = tmp_path / "Calib.toml"
    p.write_text(_pose2sim_text(_CAM))
    rig = load_pose2sim_calib(p)
    assert rig.names == ("cam_01",)
    assert (rig[0].width, rig[0].height) == (1920, 1080)
    # translation in metres in the file -> millimetres in the rig
    np.testing.assert_allclose(rig[0].T, _CAM.T, atol=1e-9)
    np.testing.assert_allclose(rig.project(_points())[0], _CAM.project(_points()), atol=1e-6)


@pytest.mark.parametrize("rig_factory", [default_rig, _skewed_rig])
def test_pose2sim_round_trip_preserves_projections(tmp_path, rig_factory):
    rig = rig_factory()
    save_pose2sim_calib(rig, tmp_path / "Calib.toml")
    back = load_pose2sim_calib(tmp_path / "Calib.toml")
    assert back.names == rig.names
    np.testing.assert_allclose(back.project(_points()), rig.project(_points()), atol=1e-6)
    assert back.allclose(rig, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("rig_factory", [default_rig, _skewed_rig])
def test_easymocap_round_trip_preserves_projections(tmp_path, rig_factory):
    rig = rig_factory()
    save_easymocap(rig, tmp_path / "intri.yml", tmp_path / "extri.yml")
    back = load_easymocap(tmp_path / "intri.yml", tmp_path / "extri.yml")
    assert back.names == rig.names
    np.testing.assert_allclose(back.project(_points()), rig.project(_points()), atol=1e-6)


def _easymocap_files(tmp_path, cam: Camera, *, intri_extra: str = "", size: bool = True):
    """intri/extri in EasyMocap's own style: %YAML:1.0, quoted names, 6 decimals, metres."""
    K, dist, rvec, tvec = cam.to_opencv()

    def mat(key: str, a: np.ndarray) -> str:
        a = np.atleast_2d(a)
        data = ", ".join(f"{x:.6f}" for x in a.ravel())
        return f"{key}: !!opencv-matrix\n  rows: {a.shape[0]}\n  cols: {a.shape[1]}\n  dt: d\n  data: [{data}]\n"

    head = f'%YAML:1.0\n---\nnames:\n  - "{cam.name}"\n'
    hw = f"H_{cam.name}: {cam.height}\nW_{cam.name}: {cam.width}\n" if size else ""
    intri = head + mat(f"K_{cam.name}", K) + mat(f"dist_{cam.name}", dist[None]) + hw + intri_extra
    extri = (
        head
        + mat(f"R_{cam.name}", rvec[:, None])
        + mat(f"Rot_{cam.name}", cam.R)
        + mat(f"T_{cam.name}", tvec[:, None] / 1000.0)
    )
    (tmp_path / "intri.yml").write_text(intri)
    (tmp_path / "extri.yml").write_text(extri)
    return tmp_path / "intri.yml", tmp_path / "extri.yml"


def test_easymocap_hand_made_files_metres_to_mm(tmp_path):
    cam = _CAM.replace(name="01")
    intri, extri = _easymocap_files(tmp_path, cam)
    rig = load_easymocap(intri, extri)
    assert rig.names == ("01",)
    # 6 decimals of metres: 1e-3 mm on T; pixel agreement to a few 1e-3 px at 4 m
    np.testing.assert_allclose(rig[0].T, cam.T, atol=1e-3)
    np.testing.assert_allclose(rig.project(_points())[0], cam.project(_points()), atol=0.01)


def test_easymocap_image_size_argument_when_file_has_none(tmp_path):
    intri, extri = _easymocap_files(tmp_path, _CAM.replace(name="c0"), size=False)
    with pytest.raises(ValueError, match=r"intri\.yml: camera 'c0' has no 'W_c0'/'H_c0'"):
        load_easymocap(intri, extri)
    rig = load_easymocap(intri, extri, image_size=(1920, 1080))
    assert rig[0].size == (1920, 1080)


def test_easymocap_rvec_and_matrix_must_agree(tmp_path):
    cam = _CAM.replace(name="c0")
    intri, extri = _easymocap_files(tmp_path, cam)
    text = extri.read_text()
    rv = cam.to_opencv()[2]
    extri.write_text(text.replace(f"{rv[0]:.6f}", f"{rv[0] + 0.01:.6f}", 1))
    with pytest.raises(ValueError, match=r"extri\.yml: 'R_c0' \(Rodrigues\) and 'Rot_c0' disagree"):
        load_easymocap(intri, extri)


def test_save_easymocap_refuses_names_that_are_not_keys(tmp_path):
    rig = CameraRig((_CAM.replace(name="cam 1"),))
    with pytest.raises(ValueError, match="'cam 1' cannot be an EasyMocap key"):
        save_easymocap(rig, tmp_path / "i.yml", tmp_path / "e.yml")


# ----------------------------------------------------------------------------- bad files
_POSE2SIM_BAD = [
    ({"size": "[ 1920.0, 0.0]"}, r"'size' must be two positive integers"),
    ({"size": "[ 1920.5, 1080.0]"}, r"'size' must be two positive integers"),
    ({"size": "[ true, 1080]"}, r"'size' must be numeric .*bool"),
    (
        {"matrix": "[[ 0.0, 0.0, 959.5], [ 0.0, 1490.0, 541.0], [ 0.0, 0.0, 1.0]]"},
        r"fx\) must be positive",
    ),
    ({"matrix": "[[ 1500.0, 0.0], [ 0.0, 1490.0]]"}, r"'K' must have shape \(3, 3\)"),
    (
        {"matrix": '[[ "1500", 0.0, 959.5], [ 0.0, 1490.0, 541.0], [ 0.0, 0.0, 1.0]]'},
        r"'K' must be numeric .*str",
    ),
    ({"distortions": "[ 0.1, 0.0, nan, 0.0]"}, r"dist must be finite"),
    ({"distortions": "[ 0.1, 0.0]"}, r"dist must have 4, 5"),
    ({"rotation": "[ 0.1, inf, 0.0]"}, r"'rotation' \(Rodrigues vector\) must be finite"),
    ({"rotation": "[ 0.1, 0.2]"}, r"'rotation' \(Rodrigues vector\) must have shape \(3,\)"),
    ({"translation": "[ 1.0, 2.0, false]"}, r"'translation' \(metres\) must be numeric .*bool"),
    ({"fisheye": "true"}, r"fisheye = true"),
    ({"fisheye": "1"}, r"'fisheye' must be true or false"),
    ({"name": "3"}, r"'name' must be a non-empty string"),
    ({"name": None}, r"missing key\(s\) \['name'\]"),
    ({"translation": None}, r"missing key\(s\) \['translation'\]"),
    ({"focal": "2.0"}, r"unknown key\(s\) \['focal'\]"),
]


@pytest.mark.parametrize(("override", "message"), _POSE2SIM_BAD)
def test_pose2sim_bad_fields_are_named(tmp_path, override, message):
    p = tmp_path / "Calib.toml"
    p.write_text(_pose2sim_text(_CAM, **override))
    with pytest.raises(ValueError, match=message) as info:
        load_pose2sim_calib(p)
    assert str(info.value).startswith(f"{p}: [cam_01]")


def test_pose2sim_not_toml_and_no_cameras(tmp_path):
    p = tmp_path / "Calib.toml"
    p.write_text("[cam_01\nname = 1\n")
    with pytest.raises(ValueError, match=r"Calib\.toml: not valid TOML"):
        load_pose2sim_calib(p)
    p.write_text("[metadata]\nadjusted = false\n")
    with pytest.raises(ValueError, match=r"Calib\.toml: no camera tables"):
        load_pose2sim_calib(p)
    p.write_bytes(b"\xff\xfe[cam]")
    with pytest.raises(ValueError, match=r"Calib\.toml: not UTF-8"):
        load_pose2sim_calib(p)


_BAD_NUMBERS = st.sampled_from(["nan", "inf", "-inf", "true", '"1.0"', "[]", "{}"])


@settings(max_examples=40, deadline=None)
@given(
    field=st.sampled_from(["size", "matrix", "distortions", "rotation", "translation"]),
    bad=_BAD_NUMBERS,
    data=st.data(),
)
def test_pose2sim_any_corrupted_number_is_refused(tmp_path_factory, field, bad, data):
    """Replace one number of one field by a bad value: a ValueError naming the table."""
    K, dist, rvec, tvec = _CAM.to_opencv()
    values = {
        "size": [1920.0, 1080.0], "matrix": K.tolist(), "distortions": dist[:4].tolist(),
        "rotation": rvec.tolist(), "translation": (tvec / 1000).tolist(),
    }  # fmt: skip
    flat = np.asarray(values[field], dtype=object).ravel()
    i = data.draw(st.integers(0, flat.size - 1))
    text = [repr(float(x)) for x in flat]
    text[i] = bad
    shape = np.shape(values[field])
    if len(shape) == 2:
        rows = [", ".join(text[r * shape[1] : (r + 1) * shape[1]]) for r in range(shape[0])]
        literal = "[" + ", ".join(f"[{r}]" for r in rows) + "]"
    else:
        literal = "[" + ", ".join(text) + "]"
    p = tmp_path_factory.mktemp("p2s") / "Calib.toml"
    p.write_text(_pose2sim_text(_CAM, **{field: literal}))
    with pytest.raises(ValueError, match=r"\[cam_01\]"):
        load_pose2sim_calib(p)


def test_easymocap_bad_files_are_named(tmp_path):
    cam = _CAM.replace(name="c0")
    intri, extri = _easymocap_files(tmp_path, cam)
    good = intri.read_text()
    intri.write_text(good.replace("dist_c0", "distortion_c0"))
    with pytest.raises(ValueError, match=r"intri\.yml: missing field 'dist_c0' \(or 'D_c0'\)"):
        load_easymocap(intri, extri)
    intri.write_text(good.replace("W_c0: 1920", "W_c0: 0"))
    with pytest.raises(ValueError, match=r"'W_c0', 'H_c0' must be two positive integers"):
        load_easymocap(intri, extri)
    intri.write_text(good.replace("W_c0: 1920", "W_c0: 19.5"))
    with pytest.raises(ValueError, match=r"'W_c0' must be an integer"):
        load_easymocap(intri, extri)
    intri.write_text(good.replace("rows: 3\n  cols: 3", "rows: 1\n  cols: 9", 1))
    with pytest.raises(ValueError, match=r"'K_c0' must have shape one of \[\(3, 3\)\]"):
        load_easymocap(intri, extri)
    intri.write_text(good.replace("K_c0: !!opencv-matrix", "K_c0: 5\nunused: !!opencv-matrix"))
    with pytest.raises(ValueError, match=r"'K_c0' must be an !!opencv-matrix"):
        load_easymocap(intri, extri)
    intri.write_text(good.replace('- "c0"', '- "c1"'))
    with pytest.raises(ValueError, match=r"extri\.yml: 'names' \['c0'\] differ"):
        load_easymocap(intri, extri)
    intri.write_text("%YAML:1.0\n---\nnames: [: :\n")
    with pytest.raises(ValueError, match=r"intri\.yml: not an OpenCV FileStorage"):
        load_easymocap(intri, extri)
    intri.write_text(good)
    e = extri.read_text()
    extri.write_text(e.replace("T_c0", "Q_c0"))
    with pytest.raises(ValueError, match=r"extri\.yml: missing field 'T_c0'"):
        load_easymocap(intri, extri)
    with pytest.raises(ValueError, match=r"nothere\.yml: missing"):
        load_easymocap(tmp_path / "nothere.yml", extri)
