"""The on-disk sequence format: round trips, lazy reading, atomic writes, bad input."""

from __future__ import annotations

import json
import pickle
import shutil
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from mocap_gym.cameras import default_rig
from mocap_gym.datasets.formats.disk import (
    SequenceWriter,
    info,
    load_sequence,
    save_sequence,
)
from mocap_gym.datasets.sequence import ArraySequence

W, H = 40, 30


def _seq(t: int = 6, seed: int = 0, *, poses: bool = True) -> ArraySequence:
    rng = np.random.default_rng(seed)
    rig = default_rig(W, H)
    masks = rng.random((t, len(rig), H, W)) > 0.6
    markers = rng.normal(0, 500, (t, 15, 3))
    markers[2, 4] = np.nan
    return ArraySequence(
        "tiny", rig, masks, markers, fps=60.0,
        poses=rng.normal(0, 0.3, (t, 51)) if poses else None,
        initial_pose=None if poses else np.zeros(51),
        subject="thin", metadata={"motion": "walk", "seed": seed},
    )  # fmt: skip


class _WithImages(ArraySequence):
    def images(self, t):
        rng = np.random.default_rng(t)
        return rng.integers(0, 256, (self.n_cameras, H, W, 3), dtype=np.uint8)


@pytest.mark.parametrize("poses", [True, False])
def test_round_trip_png(tmp_path, poses):
    seq = _seq(poses=poses)
    save_sequence(seq, tmp_path / "s")
    d = load_sequence(tmp_path / "s")
    assert len(d) == len(seq) and d.name == "tiny" and d.fps == 60.0 and d.subject == "thin"
    assert d.rig == seq.rig and d.metadata == seq.metadata
    for t in range(len(seq)):
        np.testing.assert_array_equal(d.masks(t), seq.masks(t))
    np.testing.assert_array_equal(d.markers, seq.markers)
    np.testing.assert_array_equal(d.valid, seq.valid)
    assert not d.valid[2]
    np.testing.assert_array_equal(d.initial_pose, seq.initial_pose)
    if poses:
        np.testing.assert_array_equal(d.poses, seq.poses)
    else:
        assert d.poses is None
    assert d.images(0) is None
    assert d.foreground(1).area.sum() == seq.masks(1).sum()
    with pytest.raises(IndexError):
        d.masks(len(seq))


@pytest.mark.parametrize(("masks", "images"), [("avi", "jpg"), ("mp4", "mp4"), ("png", "png")])
def test_round_trip_video_and_images(tmp_path, masks, images):
    rng = np.random.default_rng(1)
    rig = default_rig(W, H)
    t = 5
    m = np.zeros((t, len(rig), H, W), bool)
    for k in range(t):  # blobs: what masks look like (random noise would not survive a codec)
        m[k, :, 5 + k : 20 + k, 8:25] = True
    seq = _WithImages("v", rig, m, rng.normal(size=(t, 15, 3)), fps=30.0, poses=np.zeros((t, 51)))
    save_sequence(seq, tmp_path / "s", masks=masks, images=images)
    d = load_sequence(tmp_path / "s")
    for k in [0, 3, 1, 4]:  # out of order: video readers seek
        agree = (d.masks(k) == m[k]).mean()
        assert agree == 1.0 if masks == "png" else agree > 0.98
        img = d.images(k)
        assert img.shape == (len(rig), H, W, 3) and img.dtype == np.uint8
        if images == "png":
            np.testing.assert_array_equal(img, seq.images(k))
    assert info(tmp_path / "s")["images"] == images


def test_lazy_reader_memory_is_bounded(tmp_path):
    seq = _seq(t=60)
    save_sequence(seq, tmp_path / "s")
    d = load_sequence(tmp_path / "s", cache_size=3)
    frame_bytes = seq.masks(0).nbytes
    tracemalloc.start()
    try:
        for t in range(len(d)):
            d.masks(t)
            assert len(d._mask_cache) <= 3
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # the whole sequence would be 60 frames; the reader holds a handful (cache + foreground)
    assert peak < 20 * frame_bytes + 2_000_000
    d.masks(10)
    assert list(d._mask_cache) == [58, 59, 10]  # LRU: the oldest (57) evicted
    clone = pickle.loads(pickle.dumps(d))
    np.testing.assert_array_equal(clone.masks(5), seq.masks(5))


def test_interrupted_write_leaves_nothing_readable(tmp_path):
    seq = _seq()
    target = tmp_path / "s"

    def crash() -> None:
        with SequenceWriter(target, seq.rig, fps=60) as w:
            w.add_frame(0, seq.masks(0))
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        crash()
    assert not target.exists()
    partial = tmp_path / "s.partial"
    assert partial.is_dir()
    with pytest.raises(ValueError, match=r"s\.partial.*interrupted"):
        load_sequence(partial)
    with pytest.raises(ValueError, match=r"not a folder.*found s\.partial: an interrupted write"):
        load_sequence(target)
    # closing without ground truth is an error too, and still leaves only the .partial
    w = SequenceWriter(target, seq.rig, fps=60)
    w.add_frame(0, seq.masks(0))
    with pytest.raises(ValueError, match="set_ground_truth"):
        w.close()
    assert not target.exists()
    # a later successful write replaces the stale .partial
    save_sequence(seq, target)
    assert not partial.exists() and len(load_sequence(target)) == len(seq)
    with pytest.raises(FileExistsError):
        save_sequence(seq, target)
    save_sequence(_seq(t=3), target, overwrite=True)
    assert len(load_sequence(target)) == 3


def test_writer_rejects_bad_frames(tmp_path):
    seq = _seq()
    with SequenceWriter(tmp_path / "s", seq.rig, fps=60) as w:
        with pytest.raises(ValueError, match="expected frame 0"):
            w.add_frame(1, seq.masks(0))
        with pytest.raises(ValueError, match=r"masks must be \(V, H, W\)"):
            w.add_frame(0, seq.masks(0)[:, :5])
        with pytest.raises(ValueError, match="images=None"):
            w.add_frame(0, seq.masks(0), images=np.zeros((4, H, W, 3), np.uint8))
        w.add_frame(0, seq.masks(0))
        with pytest.raises(ValueError, match=r"markers \(mm\) must have shape \(N, 15, 3\)"):
            w.set_ground_truth(np.zeros((1, 14, 3)), initial_pose=np.zeros(51))
        w.set_ground_truth(np.zeros((1, 15, 3)), initial_pose=np.zeros(51))
    assert len(load_sequence(tmp_path / "s")) == 1


@pytest.fixture
def good(tmp_path) -> Path:
    return save_sequence(_seq(t=4), tmp_path / "s")


def _edit_meta(path: Path, **changes) -> None:
    meta = json.loads((path / "meta.json").read_text())
    meta.update(changes)
    (path / "meta.json").write_text(json.dumps(meta))


def test_bad_input_errors(good: Path):
    with pytest.raises(ValueError, match="not a folder"):
        load_sequence(good / "nothing")
    _edit_meta(good, version=99)
    with pytest.raises(ValueError, match="version 99 is newer"):
        load_sequence(good)
    _edit_meta(good, version=1, complete=False)
    with pytest.raises(ValueError, match="incomplete"):
        load_sequence(good)
    _edit_meta(good, complete=True)
    # a camera with a missing frame: mismatched frame counts, naming the cameras
    (good / "masks" / "BW2" / "000003.png").unlink()
    with pytest.raises(ValueError, match=r"different frame counts.*BW2.: 3"):
        load_sequence(good)
    shutil.rmtree(good / "masks" / "BW2")
    with pytest.raises(ValueError, match=r"masks/BW2: missing folder of camera 'BW2'"):
        load_sequence(good)


def test_unreadable_png_and_video(good: Path, tmp_path):
    (good / "masks" / "BW1" / "000002.png").write_bytes(b"garbage")
    d = load_sequence(good)
    d.masks(1)
    with pytest.raises(ValueError, match=r"BW1/000002\.png: unreadable image"):
        d.masks(2)
    v = save_sequence(_seq(t=3), tmp_path / "v", masks="avi")
    (v / "masks" / "BW3.avi").write_bytes(b"not a video")
    with pytest.raises(ValueError, match=r"BW3\.avi: OpenCV cannot open"):
        load_sequence(v)
    (v / "masks" / "BW3.avi").unlink()
    with pytest.raises(ValueError, match=r"BW3\.avi: missing video"):
        load_sequence(v)


def test_missing_meta_and_bad_ground_truth(good: Path):
    np.savez(good / "ground_truth.npz", markers=np.zeros((3, 15, 3)), valid=np.ones(3, bool),
             initial_pose=np.zeros(51))  # fmt: skip
    with pytest.raises(ValueError, match=r"ground_truth\.npz: 'markers' must be \(4, 15, 3\)"):
        load_sequence(good)
    (good / "meta.json").unlink()
    with pytest.raises(ValueError, match=r"meta\.json: missing"):
        load_sequence(good)


def test_info_summary(good: Path):
    s = info(good)
    assert s["n_frames"] == 4 and s["cameras"] == ["BW1", "BW2", "BW3", "BW4"]
    assert s["image_size"] == [W, H] and s["masks"] == "png" and s["images"] is None
    assert s["has_poses"] and s["n_valid"] == 3 and s["disk_bytes"] > 0
    json.dumps(s)
