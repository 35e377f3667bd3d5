"""``python -m mocap_gym.data``: info and show on a tiny sequence written to disk."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from mocap_gym.body.mesh import load_body
from mocap_gym.cameras import default_rig
from mocap_gym.datasets.cli import load_poses, main, parse_frames
from mocap_gym.datasets.formats.disk import save_sequence
from mocap_gym.datasets.sequence import ArraySequence

W, H = 80, 60
T = 4


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> tuple[Path, np.ndarray]:
    """A 4-frame sequence whose masks are the model's own silhouettes of a walk-in-place."""
    from mocap_gym.rendering import make_renderer

    body = load_body("model")
    rig = default_rig(W, H)
    poses = np.repeat(body.rest_pose()[None], T, axis=0)
    poses[:, 3 + 3 * 10] = np.linspace(0, 0.4, T)  # LHip rx
    masks = make_renderer("fast", rig, body).render(poses)
    seq = ArraySequence("tiny", rig, masks, body.markers(poses), fps=30.0, poses=poses)
    path = save_sequence(seq, tmp_path_factory.mktemp("cli") / "tiny")
    return path, poses


def test_info_text_and_json(tiny, capsys):
    path, _ = tiny
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "n_frames" in out and "BW1" in out
    assert main(["info", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_frames"] == T


def test_show_png_without_poses(tiny, tmp_path):
    path, _ = tiny
    out = tmp_path / "one.png"
    assert main(["show", str(path), "--frames", "1", "--out", str(out), "--quiet"]) == 0
    img = cv2.imread(str(out))
    assert img is not None and img.shape[1] == 2 * W  # 4 cameras: a 2 x 2 grid
    from mocap_gym.datasets.formats.disk import load_sequence

    area = load_sequence(path).masks(1).sum()
    green = (img == (39, 130, 39)).all(-1).sum()  # 0.65 * the "both" colour over black
    assert 0.9 * area <= green <= area


def test_show_video_with_ground_truth_poses(tiny, tmp_path):
    path, poses = tiny
    np.save(tmp_path / "p.npy", poses)
    out = tmp_path / "range.avi"
    rc = main(["show", str(path), "--frames", "1:4", "--out", str(out), "--poses",
               str(tmp_path / "p.npy"), "--quiet"])  # fmt: skip
    assert rc == 0
    cap = cv2.VideoCapture(str(out))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f.astype(int))
    cap.release()
    assert len(frames) == 3
    # ground-truth poses: model and mask agree, so the overlay is green, hardly red or blue
    f = frames[0]
    green = (f[..., 1] > 120) & (f[..., 2] < 100) & (f[..., 0] < 100)
    red = (f[..., 2] > 150) & (f[..., 1] < 80)
    blue = (f[..., 0] > 150) & (f[..., 1] < 120) & (f[..., 2] < 80)
    assert green.sum() > 50
    assert (red.sum() + blue.sum()) < 0.1 * green.sum()
    # a CSV with a header and only the shown rows works too
    csv = tmp_path / "p.csv"
    np.savetxt(csv, poses[1:3], delimiter=",", header=",".join(f"d{i}" for i in range(51)),
               comments="")  # fmt: skip
    assert load_poses(csv).shape == (2, 51)
    rc = main(["show", str(path), "--frames", "1:3", "--out", str(tmp_path / "r.mp4"),
               "--poses", str(csv), "--quiet", "--cameras", "BW1,BW3"])  # fmt: skip
    assert rc == 0 and (tmp_path / "r.mp4").stat().st_size > 0


def test_show_bad_arguments(tiny, tmp_path, capsys):
    path, poses = tiny
    assert main(["show", str(path), "--frames", "0:3", "--out", str(tmp_path / "x.png")]) == 2
    assert "is an image" in capsys.readouterr().err
    np.save(tmp_path / "p.npy", poses[:2])
    rc = main(["show", str(path), "--frames", "0:3", "--out", str(tmp_path / "x.avi"),
               "--poses", str(tmp_path / "p.npy")])  # fmt: skip
    assert rc == 2 and "2 poses" in capsys.readouterr().err
    assert main(["info", str(tmp_path / "nothing")]) == 2
    assert "no such sequence folder" in capsys.readouterr().err
    out = str(tmp_path / "x.png")
    for bad, expect in (
        (["--cameras", ",,"], "--cameras must name at least one camera"),
        (["--cameras", "BW9"], "not in the sequence's cameras"),
        (["--fps", "0"], "--fps must be a positive frame rate"),
        (["--fps", "nan"], "--fps must be a positive frame rate"),
    ):
        assert main(["show", str(path), "--out", out, *bad]) == 2
        err = capsys.readouterr().err
        assert expect in err and len(err.strip().splitlines()) == 1  # one line, no traceback
    with pytest.raises(ValueError, match="0 <= A < B <= 4"):
        parse_frames("3:9", 4)


def test_module_entry_point_help():
    for args in ([], ["info"], ["show"]):
        r = subprocess.run([sys.executable, "-m", "mocap_gym.data", *args, "--help"],
                           capture_output=True, text=True, timeout=60)  # fmt: skip
        assert r.returncode == 0 and "usage: python -m mocap_gym.data" in r.stdout


@pytest.mark.parametrize("content", [b"", b"\x93NUMPY", None])
def test_show_with_an_empty_or_cut_poses_file_is_one_line(tiny, tmp_path, capsys, content):
    path, _ = tiny
    bad = tmp_path / "poses.npy"
    np.save(bad, np.zeros((0, 51)))
    if content is not None:
        bad.write_bytes(content)
    rc = main(["show", str(path), "--frames", "1", "--out", str(tmp_path / "x.png"), "--poses",
               str(bad), "--quiet"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("error: ") and "poses.npy" in err
