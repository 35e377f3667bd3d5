"""Tests of mocap_gym.cameras: Bouguet projection, rigs, rig files, HumanEva .cal, OpenCV I/O."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import cv2
import numpy as np
import pytest

from mocap_gym.cameras import (
    Camera,
    CameraRig,
    default_rig,
    from_opencv,
    load_humaneva_cal,
    look_at,
    make_default_rig,
    save_humaneva_cal,
)
from mocap_gym.cameras import default as default_mod

from mocap_gym_testkit import points_near_origin, random_camera

# ---------------------------------------------------------------- helpers


def cv2_project(cam: Camera, pts: np.ndarray) -> np.ndarray:
    K, dist, rvec, tvec = cam.to_opencv()
    out, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), rvec, tvec, K, dist)
    return out.reshape(-1, 2)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def rig(rng: np.random.Generator) -> CameraRig:
    sizes = [(640, 480), (640, 480), (320, 240), (1000, 1000)]
    return CameraRig(
        tuple(random_camera(rng, f"C{i}", skew=True, size=s) for i, s in enumerate(sizes))
    )


# ---------------------------------------------------------------- projection vs OpenCV


def test_project_matches_cv2_projectPoints(rng: np.random.Generator) -> None:
    for i in range(5):
        cam = random_camera(rng, f"c{i}")
        pts = points_near_origin(rng, 200)
        uv = cam.project(pts)
        np.testing.assert_allclose(uv, cv2_project(cam, pts), rtol=1e-6, atol=1e-9)


def test_skew_matches_cv2_normalised_coordinates(rng: np.random.Generator) -> None:
    # cv2.projectPoints ignores K[0, 1]; compare against its distorted normalised coordinates.
    cam = random_camera(rng, skew=True).replace(alpha_c=0.02)
    pts = points_near_origin(rng, 100)
    _, dist, rvec, tvec = cam.to_opencv()
    xd = cv2.projectPoints(pts.reshape(-1, 1, 3), rvec, tvec, np.eye(3), dist)[0].reshape(-1, 2)
    expected = np.stack(
        [
            cam.fc[0] * (xd[:, 0] + cam.alpha_c * xd[:, 1]) + cam.cc[0],
            cam.fc[1] * xd[:, 1] + cam.cc[1],
        ],
        axis=-1,
    )
    np.testing.assert_allclose(cam.project(pts), expected, rtol=1e-6, atol=1e-9)
    assert cam.K[0, 1] == pytest.approx(cam.fc[0] * 0.02)


def test_rig_project_matches_each_camera_and_cv2(rig: CameraRig, rng: np.random.Generator) -> None:
    pts = points_near_origin(rng, 50)[None].repeat(3, axis=0) + rng.normal(0, 10, size=(3, 50, 3))
    uv, depth = rig.project_with_depth(pts)
    assert uv.shape == (3, len(rig), 50, 2)
    assert depth.shape == (3, len(rig), 50)
    assert uv.dtype == np.float64
    for v, cam in enumerate(rig):
        cuv, cdepth = cam.project_with_depth(pts)
        np.testing.assert_allclose(uv[:, v], cuv, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(depth[:, v], cdepth, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(depth[:, v], cam.to_camera_frame(pts)[..., 2], rtol=1e-12)
        if cam.alpha_c == 0:
            np.testing.assert_allclose(uv[1, v], cv2_project(cam, pts[1]), rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(rig.project(pts), uv)


@pytest.mark.parametrize("method", ["numba", "numpy"])
def test_rig_project_float32(rig: CameraRig, rng: np.random.Generator, method: str) -> None:
    pts = points_near_origin(rng, 100).reshape(2, 50, 3)
    uv32, depth32 = rig.project_with_depth(pts, dtype=np.float32, method=method)
    assert uv32.dtype == np.float32
    assert depth32.dtype == np.float32
    np.testing.assert_allclose(uv32, rig.project(pts), atol=0.05)
    with pytest.raises(ValueError, match="float64 or float32"):
        rig.project(pts, dtype=np.int32, method=method)


def test_rig_numba_and_numpy_methods_agree(rig: CameraRig, rng: np.random.Generator) -> None:
    pts = rng.uniform(-3000, 3000, size=(2, 3, 40, 3))  # some points behind some cameras
    uv_a, d_a = rig.project_with_depth(pts, method="numba")
    uv_b, d_b = rig.project_with_depth(pts, method="numpy")
    assert np.any(d_a < 0)
    front = np.broadcast_to((d_a > 0)[..., None], uv_a.shape)
    np.testing.assert_allclose(uv_a[front], uv_b[front], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(d_a, d_b, rtol=1e-12, atol=1e-9)
    # a point on a camera's focal plane gives non-finite pixels, never an exception or warning
    plain = CameraRig(
        (Camera("c", 64, 48, (50, 50), (32, 24), 0.0, np.zeros(5), np.eye(3), (0, 0, 0)),)
    )
    for method in ("numba", "numpy"):
        uv, depth = plain.project_with_depth(np.array([[100.0, 0.0, 0.0]]), method=method)
        assert depth[0, 0] == 0
        assert not np.all(np.isfinite(uv))
    with pytest.raises(ValueError, match="'numba' or 'numpy'"):
        rig.project(pts, method="torch")  # type: ignore[arg-type]


@pytest.mark.parametrize("shape", [(7, 3), (2, 7, 3), (2, 3, 7, 3)])
def test_project_batch_shapes(
    rig: CameraRig, rng: np.random.Generator, shape: tuple[int, ...]
) -> None:
    pts = rng.uniform(-500, 500, size=shape)
    assert rig.project(pts).shape == (*shape[:-2], len(rig), shape[-2], 2)
    assert rig[0].project(pts).shape == (*shape[:-1], 2)
    flat = rig.project(pts.reshape(-1, 3))
    np.testing.assert_allclose(
        np.moveaxis(rig.project(pts), -3, 0).reshape(len(rig), -1, 2), flat, rtol=1e-12, atol=1e-9
    )


@pytest.mark.parametrize("shape", [(5,), (5, 2), (2, 5, 4), ()])
def test_project_rejects_bad_point_shapes(rig: CameraRig, shape: tuple[int, ...]) -> None:
    pts = np.zeros(shape)
    with pytest.raises(ValueError, match=r"\(N, P, 3\).*got shape"):
        rig.project(pts)
    if len(shape) >= 1:
        with pytest.raises(ValueError, match=r"\(\.\.\., P, 3\).*got shape"):
            rig[0].project(pts)


def test_principal_point_and_depth_on_axis(rng: np.random.Generator) -> None:
    cam = random_camera(rng, skew=True)
    axis = cam.R[2]  # optical axis in world coordinates
    uv, depth = cam.project_with_depth(cam.center + np.array([1000.0, 2500.0])[:, None] * axis)
    np.testing.assert_allclose(uv, [cam.cc, cam.cc], atol=1e-9)
    np.testing.assert_allclose(depth, [1000.0, 2500.0], rtol=1e-12)
    behind = cam.project_with_depth(cam.center - 100.0 * axis + 1.0)[1]
    assert behind < 0


# ---------------------------------------------------------------- scaling and pixel convention


def test_scaled_follows_pixel_centre_convention(rig: CameraRig, rng: np.random.Generator) -> None:
    pts = points_near_origin(rng, 100)
    for cam in rig:
        for w, h in [(cam.width // 2, cam.height // 2), (cam.width * 3, cam.height * 2)]:
            small = cam.scaled(w, h)
            assert (small.width, small.height) == (w, h)
            s = np.array([w / cam.width, h / cam.height])
            np.testing.assert_allclose(
                small.project(pts), (cam.project(pts) + 0.5) * s - 0.5, rtol=1e-12, atol=1e-9
            )
            assert small.scaled(cam.width, cam.height).allclose(cam, rtol=1e-12)
    # the image's corners map onto the new image's corners
    cam = rig[0].scaled(320, 240)
    assert cam.cc == pytest.approx((rig[0].cc + 0.5) * 0.5 - 0.5)
    scaled_rig = rig.scaled(320, 240)
    assert all(c.size == (320, 240) for c in scaled_rig)


def test_in_image_uses_pixel_edges() -> None:
    cam = Camera("c", 4, 3, (100, 100), (1.5, 1.0), 0.0, np.zeros(5), np.eye(3), (0, 0, 0))
    rig = CameraRig((cam,))
    uv = np.array([[[-0.5, -0.5], [3.5, 2.5], [-0.51, 0.0], [0.0, 2.51]]])
    np.testing.assert_array_equal(rig.in_image(uv), [[True, True, False, False]])
    np.testing.assert_array_equal(rig.in_image(uv, margin=0.1), [[False, False, False, False]])
    np.testing.assert_array_equal(
        rig.in_image(uv, depth=np.array([[1.0, -1.0, 1.0, 1.0]])), [[True, False, False, False]]
    )


# ---------------------------------------------------------------- construction and validation


def test_properties_K_center_and_look_at() -> None:
    eye = np.array([3000.0, -2000.0, 1800.0])
    cam = look_at(eye, (0, 0, 900), name="L", width=640, height=480, fc=800.0)
    np.testing.assert_allclose(cam.center, eye, atol=1e-9)
    np.testing.assert_allclose(
        cam.project(np.array([[0.0, 0.0, 900.0]])), [[319.5, 239.5]], atol=1e-9
    )
    uv = cam.project(np.array([[0.0, 0.0, 900.0], [0.0, 0.0, 1900.0]]))
    assert uv[1, 1] < uv[0, 1]  # world up is image up
    np.testing.assert_allclose(cam.K, [[800, 0, 319.5], [0, 800, 239.5], [0, 0, 1]])
    with pytest.raises(ValueError, match="parallel"):
        look_at((0, 0, 3000), (0, 0, 0), name="x", width=10, height=10, fc=10)
    with pytest.raises(ValueError, match="must differ"):
        look_at((1, 2, 3), (1, 2, 3), name="x", width=10, height=10, fc=10)


def _good_fields() -> dict:
    return {
        "name": "c", "width": 640, "height": 480, "fc": [800.0, 810.0], "cc": [320.0, 240.0],
        "alpha_c": 0.0, "kc": [-0.2, 0.1, 0.001, -0.001, 0.0], "R": np.eye(3), "T": [0.0, 0.0, 4000.0],
    }  # fmt: skip


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("fc", [800.0], r"'fc' must have shape \(2,\), got shape \(1,\)"),
        ("fc", [800.0, np.nan], "'fc' must be finite"),
        ("fc", [800.0, -1.0], "'fc' must be positive"),
        ("cc", [[320.0, 240.0]], r"'cc' must have shape \(2,\), got shape \(1, 2\)"),
        ("kc", [0.0] * 4, r"'kc' must have shape \(5,\), got shape \(4,\)"),
        ("kc", [0.0, np.inf, 0, 0, 0], "'kc' must be finite"),
        ("alpha_c", [0.0, 0.0], r"'alpha_c' must have shape \(\), got shape \(2,\)"),
        ("R", np.eye(3)[:2], r"'R' must have shape \(3, 3\), got shape \(2, 3\)"),
        ("R", np.diag([1.0, 1.0, -1.0]), "rotation matrix.*det = -1"),
        ("R", np.eye(3) * 1.01, "rotation matrix.*max"),
        ("T", [0.0, 0.0], r"'T' must have shape \(3,\), got shape \(2,\)"),
        ("T", [0.0, np.nan, 1.0], "'T' must be finite"),
        ("T", "abc", "'T' must be numeric"),
        ("width", 0, "'width' must be a positive integer, got 0"),
        ("height", 240.5, "'height' must be a positive integer, got 240.5"),
        ("width", True, "'width' must be a positive integer"),
        ("name", "", "'name' must be a non-empty string"),
    ],
)
def test_camera_validation(field: str, value: object, match: str) -> None:
    fields = _good_fields()
    fields[field] = value
    with pytest.raises(ValueError, match=match):
        Camera(**fields)


def test_camera_is_immutable_and_equality() -> None:
    cam = Camera(**_good_fields())
    with pytest.raises(AttributeError):
        cam.fc = np.ones(2)  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        cam.fc[0] = 1.0
    assert cam == Camera(**_good_fields())
    assert cam != cam.replace(T=[0.0, 0.0, 4000.001])
    assert cam.allclose(cam.replace(T=[0.0, 0.0, 4000.0 + 1e-7]), rtol=1e-9)
    with pytest.raises(ValueError, match="unknown fields"):
        cam.replace(focal=3)


def test_rig_validation_and_access(rig: CameraRig) -> None:
    with pytest.raises(ValueError, match="at least one camera"):
        CameraRig(())
    with pytest.raises(ValueError, match=r"unique.*\['C0'\]"):
        CameraRig((rig[0], rig[0]))
    with pytest.raises(ValueError, match="must be a Camera"):
        CameraRig((rig[0], "C1"))  # type: ignore[arg-type]
    assert rig["C2"] is rig[2]
    with pytest.raises(KeyError, match="C9"):
        rig["C9"]
    assert rig.R.shape == (4, 3, 3)
    assert rig.kc.shape == (4, 5)
    np.testing.assert_array_equal(rig.sizes, [[640, 480], [640, 480], [320, 240], [1000, 1000]])
    np.testing.assert_allclose(rig.centers, [c.center for c in rig])
    assert pickle.loads(pickle.dumps(rig)) == rig


# ---------------------------------------------------------------- OpenCV import/export


def test_opencv_round_trip(rig: CameraRig, rng: np.random.Generator) -> None:
    pts = points_near_origin(rng, 20)
    for cam in rig:
        K, dist, rvec, tvec = cam.to_opencv()
        assert [a.shape for a in (K, dist, rvec, tvec)] == [(3, 3), (5,), (3,), (3,)]
        back = from_opencv(K, dist, rvec, tvec, cam.width, cam.height, cam.name)
        assert back.allclose(cam, rtol=1e-9, atol=1e-9)
        back_R = Camera.from_opencv(
            K, dist.reshape(1, 5), cam.R, tvec.reshape(3, 1), cam.width, cam.height, cam.name
        )
        assert back_R == cam
        np.testing.assert_allclose(back.project(pts), cam.project(pts), rtol=1e-9)


def test_opencv_dist_lengths() -> None:
    K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    args = (np.zeros(3), [0, 0, 4000.0], 640, 480, "cv")
    assert from_opencv(K, [-0.2, 0.1, 0.01, 0.02], *args).kc.tolist() == [
        -0.2,
        0.1,
        0.01,
        0.02,
        0.0,
    ]
    assert from_opencv(K, None, *args).kc.tolist() == [0.0] * 5
    for n in (8, 12, 14):
        d = np.zeros(n)
        d[:5] = [-0.2, 0.1, 0.0, 0.0, 0.03]
        assert from_opencv(K, d, *args).kc[4] == 0.03
        d[n - 1] = 0.5
        with pytest.raises(ValueError, match=f"{n} coefficients with non-zero terms past k3"):
            from_opencv(K, d, *args)
    with pytest.raises(ValueError, match=r"4, 5 .*got 6"):
        from_opencv(K, np.zeros(6), *args)
    with pytest.raises(ValueError, match="must be finite"):
        from_opencv(K, [np.nan, 0, 0, 0, 0], *args)
    bad_K = K.copy()
    bad_K[2, 2] = 2.0
    with pytest.raises(ValueError, match="K must be"):
        from_opencv(bad_K, None, *args)
    with pytest.raises(ValueError, match=r"R must be a \(3, 3\) matrix or a \(3,\) rvec"):
        from_opencv(K, None, np.zeros(4), [0, 0, 1.0], 640, 480, "cv")


# ---------------------------------------------------------------- rig files


def test_rig_save_load_round_trip(rig: CameraRig, tmp_path: Path) -> None:
    path = tmp_path / "rig.json"
    rig.save(path)
    loaded = CameraRig.load(path)
    assert loaded == rig  # exact: numbers are written with round-trip repr
    data = json.loads(path.read_text())
    assert (data["format"], data["version"], data["units"]) == ("mocap_gym.rig", 1, "mm")
    assert [c["name"] for c in data["cameras"]] == list(rig.names)


def _write(tmp_path: Path, data: object) -> Path:
    path = tmp_path / "bad_rig.json"
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d["cameras"][1].pop("kc"), r"camera 1 \('C1'\): missing field\(s\) \['kc'\]"),
        (lambda d: d["cameras"][0].pop("name"), r"camera 0: missing field\(s\) \['name'\]"),
        (
            lambda d: d["cameras"][2].update(fc=[1.0, float("nan")]),
            r"camera 2 \('C2'\).*'fc' must be finite",
        ),
        (
            lambda d: d["cameras"][2].update(R=[[1, 0, 0], [0, 1, 0]]),
            r"camera 2 \('C2'\).*'R' must have shape",
        ),
        (
            lambda d: d["cameras"][0].update(width=640.0),
            r"camera 0 \('C0'\): field 'width' must be an integer",
        ),
        (
            lambda d: d["cameras"][3].update(focal=1),
            r"camera 3 \('C3'\): unknown field\(s\) \['focal'\]",
        ),
        (lambda d: d["cameras"][3].update(name="C0"), "duplicates"),
        (lambda d: d.update(format="other"), "'format' must be 'mocap_gym.rig'"),
        (lambda d: d.update(version=2), "'version' must be 1, got 2"),
        (lambda d: d.update(units="m"), "'units' must be 'mm'"),
        (lambda d: d.pop("units"), "missing top-level field 'units'"),
        (lambda d: d.update(cameras=[]), "'cameras' must be a non-empty list"),
    ],
)
def test_rig_load_errors_name_file_camera_and_field(
    rig: CameraRig, tmp_path: Path, mutate, match: str
) -> None:
    data = rig.to_dict()
    mutate(data)
    path = _write(tmp_path, data)
    with pytest.raises(ValueError, match=match) as info:
        CameraRig.load(path)
    assert str(path) in str(info.value)


def test_rig_load_rejects_invalid_json(tmp_path: Path) -> None:
    for text in ('{"format": "mocap_gym.rig", ', "[1, 2]"):
        path = _write(tmp_path, text)
        with pytest.raises(ValueError, match=r"bad_rig\.json"):
            CameraRig.load(path)


# ---------------------------------------------------------------- HumanEva .cal


def test_humaneva_cal_round_trip(rig: CameraRig, tmp_path: Path) -> None:
    cam = rig[1]
    # exactly the HumanEva layout: fc, cc, alpha_c, kc, R (row-major), T; mixed line breaks.
    v = [*cam.fc, *cam.cc, cam.alpha_c, *cam.kc, *cam.R.ravel(), *cam.T]
    groups = [v[0:2], v[2:4], v[4:5], v[5:10], v[10:13], v[13:16], v[16:19], v[19:22]]
    path = tmp_path / "BW2.cal"
    path.write_text("\n".join("\t".join(repr(float(x)) for x in g) for g in groups) + "\n")
    loaded = load_humaneva_cal(path)
    assert (loaded.name, loaded.size) == ("BW2", (640, 480))
    assert loaded == cam.replace(name="BW2", width=640, height=480)
    named = load_humaneva_cal(path, name="X", width=cam.width, height=cam.height)
    assert named == cam.replace(name="X")
    # the writer produces a file the reader reads back exactly
    save_humaneva_cal(cam, tmp_path / "out.cal")
    assert (
        load_humaneva_cal(tmp_path / "out.cal", name=cam.name, width=cam.width, height=cam.height)
        == cam
    )


def test_humaneva_cal_errors(rig: CameraRig, tmp_path: Path) -> None:
    cam = rig[0]
    good = [float(x) for x in (*cam.fc, *cam.cc, cam.alpha_c, *cam.kc, *cam.R.ravel(), *cam.T)]
    path = tmp_path / "BW1.cal"
    path.write_text(" ".join(map(repr, good[:-1])))
    with pytest.raises(ValueError, match=r"22 numbers.*got 21") as info:
        load_humaneva_cal(path)
    assert "BW1.cal" in str(info.value)
    path.write_text(" ".join(map(repr, [*good, 1.0])))
    with pytest.raises(ValueError, match="got 23"):
        load_humaneva_cal(path)
    path.write_text(" ".join(["abc", *map(repr, good[1:])]))
    with pytest.raises(ValueError, match="must be a number"):
        load_humaneva_cal(path)
    bad = list(good)
    bad[10] = 2.0  # R[0, 0]
    path.write_text(" ".join(map(repr, bad)))
    with pytest.raises(ValueError, match=r"BW1\.cal.*rotation matrix"):
        load_humaneva_cal(path)


# ---------------------------------------------------------------- default rig


def test_shipped_default_rig_matches_generator() -> None:
    shipped = CameraRig.load(default_mod.DEFAULT_RIG_PATH)
    assert shipped.allclose(make_default_rig(), rtol=1e-12, atol=1e-9), (
        "assets/default_rig.json is out of date: run `python -m mocap_gym.cameras.default`"
    )
    assert default_mod.main(["--check"]) == 0
    assert default_rig() == shipped


def test_default_rig_main_writes_file(tmp_path: Path) -> None:
    out = tmp_path / "rig.json"
    assert default_mod.main(["--out", str(out)]) == 0
    assert CameraRig.load(out) == make_default_rig()
    out.write_text("{}")
    assert default_mod.main(["--check", "--out", str(out)]) == 1


def test_default_rig_is_humaneva_like() -> None:
    rig = default_rig()
    assert rig.names == ("BW1", "BW2", "BW3", "BW4")
    assert all(c.size == (640, 480) for c in rig)
    centres = rig.centers
    dist = np.linalg.norm(centres - [0, 0, 900], axis=1)
    assert np.all((dist > 3500) & (dist < 4500))
    assert np.all((centres[:, 2] > 1700) & (centres[:, 2] < 2300))
    az = np.sort(np.degrees(np.arctan2(centres[:, 1], centres[:, 0])) % 360)
    gaps = np.diff(np.append(az, az[0] + 360))
    assert np.all((gaps > 75) & (gaps < 105))  # about 90° apart
    assert np.ptp(gaps) > 1  # but not symmetric
    assert np.all((rig.kc[:, 0] < -0.15) & (rig.kc[:, 0] > -0.35))
    # every camera looks at the subject's centre
    np.testing.assert_allclose(rig.project(np.array([[0.0, 0.0, 900.0]]))[:, 0], rig.cc, atol=1e-6)
    # a 1.8 m subject at the centre spans 50-70% of the image height
    uv = rig.project(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1800.0]]))
    frac = (uv[:, 0, 1] - uv[:, 1, 1]) / 480
    assert np.all((frac > 0.5) & (frac < 0.7)), frac


def test_default_rig_sees_subject_anywhere_within_one_metre() -> None:
    rig = default_rig()
    g = np.linspace(-1300, 1300, 27)  # root within ±1 m, body within 0.3 m of it
    z = np.linspace(0, 1950, 14)
    pts = np.stack(np.meshgrid(g, g, z, indexing="ij"), axis=-1).reshape(-1, 3)
    uv, depth = rig.project_with_depth(pts)
    assert np.all(rig.in_image(uv, depth, margin=5.0))


def test_default_rig_scaled() -> None:
    small = default_rig(320, 240)
    assert small.allclose(default_rig().scaled(320, 240), rtol=1e-12)
    assert all(c.size == (320, 240) for c in small)
