"""HumanEva-I loader end to end on small files written in exactly HumanEva's layout."""

from __future__ import annotations

import struct
from pathlib import Path

import cv2
import numpy as np
import pytest
import scipy.io

from mocap_gym.body.skeleton import MARKERS
from mocap_gym.cameras import default_rig, save_humaneva_cal
from mocap_gym.datasets.formats.c3d import read_c3d
from mocap_gym.datasets.formats.humaneva import (
    harrington_hips,
    load_humaneva,
    read_ofs,
    virtual_joints,
)
from mocap_gym.datasets.synthetic.background import BackgroundModel

W, H = 64, 48
N_VIDEO = 20  # video frames per camera
N_MOCAP = 29  # mocap rows (120 Hz): rows beyond 28 do not exist
BAD_ROW = 20  # mocap row with an invalid knee marker -> reference video frame 10


# ----------------------------------------------------------------------------- a C3D writer
def _param(gid: int, name: str, dtype: int, dims: list[int], data: bytes) -> bytes:
    rest = bytes([dtype & 0xFF, len(dims), *dims]) + data + b"\x00"
    nm = name.encode()
    return struct.pack("<bb", len(nm), gid) + nm + struct.pack("<h", 2 + len(rest)) + rest


def write_c3d(path: Path, points: np.ndarray, labels: list[str], rate: float, *, as_float: bool):
    """Minimal Intel C3D: header, POINT group, point data; NaN points written invalid."""
    t, p, _ = points.shape
    scale = -0.1 if as_float else 0.1
    width = max(len(s) for s in labels)
    lab = b"".join(s.ljust(width).encode() for s in labels)
    body = (
        struct.pack("<bb", 5, -1) + b"POINT" + struct.pack("<h", 3) + b"\x00"
        + _param(1, "USED", 2, [], struct.pack("<h", p))
        + _param(1, "SCALE", 4, [], struct.pack("<f", scale))
        + _param(1, "RATE", 4, [], struct.pack("<f", rate))
        + _param(1, "DATA_START", 2, [], struct.pack("<h", 3))
        + _param(1, "UNITS", -1, [2], b"mm")
        + _param(1, "LABELS", -1, [width, p], lab)
    )  # fmt: skip
    params = bytes([1, 0x50, 1, 84]) + body + b"\x00\x00"
    params = params.ljust(512, b"\x00")
    header = bytearray(512)
    header[0], header[1] = 2, 0x50
    struct.pack_into("<HHHHH", header, 2, p, 0, 1, t, 0)
    struct.pack_into("<f", header, 12, scale)
    struct.pack_into("<HH", header, 16, 3, 0)
    struct.pack_into("<f", header, 20, rate)
    bad = ~np.isfinite(points).all(-1)
    data = np.zeros((t, p, 4))
    data[..., :3] = np.where(bad[..., None], 0, points)
    data[..., 3] = np.where(bad, -1, 2)
    if as_float:
        raw = data.astype("<f4").tobytes()
    else:
        data[..., :3] /= scale
        raw = np.round(data).astype("<i2").tobytes()
    path.write_bytes(bytes(header) + params + raw)


# ----------------------------------------------------------------------------- the fixture
def _axes():
    """World axes of the subject: anterior -Y, superior +Z, right -X."""
    return np.array([0, -1.0, 0]), np.array([0, 0, 1.0]), np.array([-1.0, 0, 0])


PW, PD = 250.0, 160.0


def _design(n: int):
    """Designed joints (n, 15, 3) and the raw markers that produce them."""
    from mocap_gym.body.mesh import load_body

    body = load_body("model")
    rest = body.markers(body.rest_pose()[None])[0]
    walk = np.arange(n)[:, None] * np.array([0.0, -10.0, 0.0])  # 10 mm per mocap row along -Y
    joints = rest[None] + walk[:, None]
    ant, sup, right = _axes()
    mid_asis = joints[:, MARKERS.index("pelvis")] + 90.0 * sup
    ax, ay, az = -0.24 * PD - 9.9, -0.30 * PW - 10.9, 0.33 * PW + 7.3
    joints[:, MARKERS.index("l_hip")] = mid_asis + ax * ant + ay * sup - az * right
    joints[:, MARKERS.index("r_hip")] = mid_asis + ax * ant + ay * sup + az * right
    joints[:, 0] = (joints[:, MARKERS.index("l_hip")] + joints[:, MARKERS.index("r_hip")]) / 2
    j = {m: joints[:, i] for i, m in enumerate(MARKERS)}
    e = np.array([0.0, 0.0, 20.0])
    f = np.array([30.0, 0.0, 0.0])
    mk = {
        "LASI": mid_asis - PW / 2 * right, "RASI": mid_asis + PW / 2 * right,
        "LPSI": mid_asis - PD * ant - 40 * right, "RPSI": mid_asis - PD * ant + 40 * right,
        "LFHD": j["head"] + e + f, "RFHD": j["head"] + e - f,
        "LBHD": j["head"] - e + f, "RBHD": j["head"] - e - f,
        "C7": j["thorax"] + f, "CLAV": j["thorax"] - f,
        "LSHO": j["l_shoulder"], "RSHO": j["r_shoulder"],
        "LELB": j["l_elbow"], "RELB": j["r_elbow"],
        "LWRA": j["l_wrist"] + f, "LWRB": j["l_wrist"] - f,
        "RWRA": j["r_wrist"] + f, "RWRB": j["r_wrist"] - f,
        "LKNE": j["l_knee"], "RKNE": j["r_knee"], "LANK": j["l_ankle"], "RANK": j["r_ankle"],
        "LTOE": j["l_ankle"] - 100 * ant,  # an unused marker
    }  # fmt: skip
    labels = list(mk)
    points = np.stack([mk[k] for k in labels], axis=1)
    return joints, points, [f"S1:{k}" for k in labels]


def _scene(rng: np.random.Generator) -> np.ndarray:
    tiles = rng.integers(40, 200, (H // 8 + 1, W // 8 + 1, 3))
    return np.repeat(np.repeat(tiles, 8, 0), 8, 1)[:H, :W].astype(np.float64)


def _frame(scene, f: int, rng) -> np.ndarray:
    img = scene.copy()
    img[:6, :6] = 10 + 10 * f  # frame code, read back by the tests
    x = 10 + f
    img[15:40, x : x + 12] = (230, 30, 230)  # the "subject"
    return np.clip(img + rng.normal(0, 1.5, img.shape), 0, 255).astype(np.uint8)


def _write_video(path: Path, frames) -> None:
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 60, (W, H), True)
    assert vw.isOpened()
    for fr in frames:
        vw.write(fr)
    vw.release()


OFS = {"C1": (1, 1, 2), "C2": (3, 1, 2)}  # C2 runs 2 video frames ahead of C1


@pytest.fixture(scope="module")
def humaneva_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("humaneva")
    s = root / "S1"
    for d in ("Mocap_Data", "Image_Data", "Sync_Data", "Calibration_Data", "Background"):
        (s / d).mkdir(parents=True)
    rng = np.random.default_rng(3)
    joints, points, labels = _design(N_MOCAP)
    points[BAD_ROW, labels.index("S1:LKNE")] = np.nan
    write_c3d(s / "Mocap_Data" / "Walking_1.c3d", points, labels, 120.0, as_float=True)
    jm = joints.copy()
    jm[BAD_ROW] = np.nan
    scipy.io.savemat(
        s / "Mocap_Data" / "Walking_1.mat",
        {"virtual_joints": joints.reshape(N_MOCAP, 45), "valid": np.isfinite(jm).all((1, 2))},
    )
    rig = default_rig(W, H)
    for cam, bw in (("C1", "BW1"), ("C2", "BW2")):
        save_humaneva_cal(rig[bw], s / "Calibration_Data" / f"{cam}.cal")
        (s / "Sync_Data" / f"Walking_1_({cam}).ofs").write_text(" ".join(map(str, OFS[cam])))
        scene = _scene(rng)
        _write_video(s / "Image_Data" / f"Walking_1_({cam}).avi", [_frame(scene, f, rng) for f in range(N_VIDEO)])  # fmt: skip
        bg = [np.clip(scene + rng.normal(0, 1.5, scene.shape), 0, 255).astype(np.uint8) for _ in range(8)]  # fmt: skip
        for b in bg:
            b[:6, :6] = 0
        _write_video(s / "Background" / f"Background_1_({cam}).avi", bg)
    np.save(root / "joints.npy", joints)
    return root


def _code(img: np.ndarray) -> int:
    return round((img[1:5, 1:5].mean() - 10) / 10)


# ----------------------------------------------------------------------------- tests
@pytest.mark.parametrize("as_float", [True, False])
def test_c3d_round_trip(tmp_path, as_float):
    rng = np.random.default_rng(0)
    pts = rng.uniform(-2000, 2000, (7, 3, 3))
    pts[2, 1] = np.nan
    write_c3d(tmp_path / "a.c3d", pts, ["A", "LONGNAME", "C"], 120.0, as_float=as_float)
    c = read_c3d(tmp_path / "a.c3d")
    assert c.labels == ("A", "LONGNAME", "C")
    assert c.rate == 120.0
    assert np.isnan(c.points[2, 1]).all() and c.residuals[2, 1] == -1
    ok = np.isfinite(pts)
    np.testing.assert_allclose(c.points[ok], pts[ok], atol=1e-3 if as_float else 0.051)


def test_c3d_truncated_is_named(tmp_path):
    pts = np.zeros((5, 2, 3)) + 1
    write_c3d(tmp_path / "a.c3d", pts, ["A", "B"], 120.0, as_float=True)
    data = (tmp_path / "a.c3d").read_bytes()
    (tmp_path / "b.c3d").write_bytes(data[:-40])
    with pytest.raises(ValueError, match=r"b\.c3d.*truncated"):
        read_c3d(tmp_path / "b.c3d")
    (tmp_path / "c.c3d").write_bytes(b"\x00" * 600)
    with pytest.raises(ValueError, match=r"c\.c3d.*not a readable C3D"):
        read_c3d(tmp_path / "c.c3d")


def test_harrington_numbers():
    ant, sup, right = _axes()
    mid = np.array([100.0, 200.0, 900.0])
    left, r = harrington_hips(mid - PW / 2 * right, mid + PW / 2 * right, mid - PD * ant)
    np.testing.assert_allclose(r, mid + (-48.3) * ant + (-85.9) * sup + 89.8 * right)
    np.testing.assert_allclose(left, mid + (-48.3) * ant + (-85.9) * sup - 89.8 * right)


def test_virtual_joints_from_markers():
    joints, points, labels = _design(4)
    np.testing.assert_allclose(virtual_joints(points, labels), joints, atol=1e-9)
    with pytest.raises(ValueError, match="l_knee"):
        virtual_joints(points, [lb.replace("LKNE", "XXX") for lb in labels], source="f.c3d")


def test_load_end_to_end(humaneva_root):
    joints = np.load(humaneva_root / "joints.npy")
    seq = load_humaneva(humaneva_root, "S1", "Walking", 1, cameras=("C1", "C2"))
    # frame-6 start; C2's video is 2 frames ahead, so the sequence ends at C2's last frame
    assert seq.video_frames[0, 0] == 6
    np.testing.assert_array_equal(seq.video_frames[1], seq.video_frames[0] + 2)
    assert len(seq) == N_VIDEO - 2 - 6
    assert seq.fps == 60.0 and seq.rig.names == ("C1", "C2")
    # sync: sequence frame k is reference video frame 6 + k, mocap row 2 * (6 + k)
    for k in (0, 3, len(seq) - 1):
        imgs = seq.images(k)
        assert _code(imgs[0]) == 6 + k and _code(imgs[1]) == 8 + k
        row = 2 * (6 + k)
        if row < N_MOCAP and row != BAD_ROW:
            assert seq.valid[k]
            np.testing.assert_allclose(seq.markers[k], joints[row], atol=1e-2)
    # invalid mocap: the bad knee marker (row 20 = ref frame 10) and rows past the recording
    assert not seq.valid[10 - 6] and np.isnan(seq.markers[10 - 6, MARKERS.index("l_knee")]).all()
    assert seq.valid[: 10 - 6].all()
    expect_valid = np.array([(r < N_MOCAP and r != BAD_ROW) for r in 2 * (6 + np.arange(len(seq)))])
    np.testing.assert_array_equal(seq.valid, expect_valid)
    # masks from background subtraction find the moving subject and little else
    m = seq.masks(2)
    f = 6 + 2
    for v, ff in enumerate((f, f + 2)):
        x = 10 + ff
        assert m[v, 17:38, x + 2 : x + 10].mean() > 0.9
        assert m[v, 20:, 40 if x < 30 else 0 :][:, :10].mean() < 0.05
    assert seq.initial_pose.shape == (51,)
    np.testing.assert_allclose(seq.initial_pose[:3], seq.markers[0, 0])


def test_mat_export_matches_c3d(humaneva_root):
    a = load_humaneva(humaneva_root, cameras=("C1",), mocap="c3d", n_frames=6)
    b = load_humaneva(humaneva_root, cameras=("C1",), mocap="mat", n_frames=6)
    assert b.metadata["joints"] == "precomputed" and a.metadata["joints"] == "markers"
    np.testing.assert_array_equal(a.valid, b.valid)
    np.testing.assert_allclose(a.markers[a.valid], b.markers[b.valid], atol=1e-2)


def test_bad_inputs_are_named(humaneva_root, tmp_path):
    with pytest.raises(ValueError, match=r"Walking_1_\(C3\)\.avi: missing"):
        load_humaneva(humaneva_root, cameras=("C1", "C3"))
    with pytest.raises(ValueError, match="Jog_1"):
        load_humaneva(humaneva_root, action="Jog")
    (tmp_path / "x.ofs").write_text("1 2")
    with pytest.raises(ValueError, match=r"x\.ofs: a \.ofs file holds 3 numbers"):
        read_ofs(tmp_path / "x.ofs")
    bad = tmp_path / "bad.avi"
    bad.write_bytes(b"not a video" * 100)
    with pytest.raises(ValueError, match=r"bad\.avi"):
        load_humaneva(humaneva_root, cameras=("C1",), background={"C1": bad})


def test_background_model_shadow_suppression():
    rng = np.random.default_rng(1)
    scene = _scene(rng)
    bm = BackgroundModel().fit(
        np.stack([np.clip(scene + rng.normal(0, 2, scene.shape), 0, 255).astype(np.uint8) for _ in range(10)])
    )  # fmt: skip
    img = scene.copy()
    img[5:30, 5:25] = (230, 30, 230)  # object of another colour
    img[30:, 30:] *= 0.7  # a shadow
    fg = bm.foreground(np.clip(img + rng.normal(0, 2, img.shape), 0, 255).astype(np.uint8))
    assert fg[7:28, 7:23].mean() > 0.95
    assert fg[32:, 32:].mean() < 0.05
    plain = BackgroundModel(method="mahalanobis").fit(np.stack([scene.astype(np.uint8)] * 3))
    assert plain.foreground(img.astype(np.uint8))[32:, 32:].mean() > 0.9  # no shadow model
    with pytest.raises(ValueError, match="fit"):
        BackgroundModel().foreground(img.astype(np.uint8))


def test_humaneva_sequence_saves_to_disk_format(humaneva_root, tmp_path):
    from mocap_gym.datasets.formats.disk import load_sequence, save_sequence

    seq = load_humaneva(humaneva_root, cameras=("C1", "C2"), n_frames=4)
    save_sequence(seq, tmp_path / "he", images="png")
    d = load_sequence(tmp_path / "he")
    assert d.rig == seq.rig and d.poses is None and d.metadata["action"] == "Walking"
    for t in range(4):
        np.testing.assert_array_equal(d.masks(t), seq.masks(t))
        np.testing.assert_array_equal(d.images(t), seq.images(t))
    np.testing.assert_array_equal(d.markers, seq.markers)
