"""The builtin and cmu suites: names, deterministic ground truth, cache, CLI, bad input."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from mocap_gym.body.mesh import load_body
from mocap_gym.datasets import suites
from mocap_gym.datasets.suites import (
    CMU_CLIPS,
    generate_suite,
    get_sequence,
    sequence_motion,
    sequence_names,
    split_name,
    suite_names,
)

MOTIONS = Path(__file__).resolve().parents[2] / "shared" / "motions"
needs_motions = pytest.mark.skipif(
    not all((MOTIONS / f).is_file() for f in CMU_CLIPS.values()),
    reason=f"CMU clips not found in {MOTIONS}",
)


def _gl_or_skip() -> None:
    from mocap_gym.rendering.gl import GLUnavailableError, import_pyrender

    try:
        import_pyrender()
    except GLUnavailableError as exc:
        pytest.skip(f"no headless GL / pyrender: {exc}")


# ----------------------------------------------------------------------------------- names
def test_suite_and_sequence_names():
    assert suite_names() == ["builtin-small", "builtin-full", "cmu-small", "cmu-full"]
    for s in suite_names():
        names = sequence_names(s)
        assert len(names) == 9 and len(set(names)) == 9
        assert all(n.startswith(s + "/") for n in names)
    assert "builtin-small/S1_walking" in sequence_names("builtin-small")
    assert split_name("cmu-full/S3_gesturing")[:3] == ("cmu", "S3", "gesturing")
    assert split_name("builtin-small/S2_boxing")[3].n_frames == suites.VARIANTS["small"].n_frames


@pytest.mark.parametrize(
    ("name", "close"),
    [
        ("builtin-small/S1_walkin", "builtin-small/S1_walking"),
        ("builtin-smal/S2_boxing", "builtin-small/S2_boxing"),
        ("cmu-small/s3_gesturing", "cmu-small/S3_gesturing"),
    ],
)
def test_unknown_name_suggests_close_matches(name, close):
    with pytest.raises(ValueError, match="unknown sequence") as info:
        get_sequence(name)
    assert close in str(info.value)


def test_unknown_suite():
    with pytest.raises(ValueError, match="did you mean 'builtin-small'"):
        sequence_names("builtin-smal")


# ----------------------------------------------------------------------------------- motion
def test_builtin_ground_truth_is_deterministic():
    for name in sequence_names("builtin-small"):
        a, da = sequence_motion(name)
        b, db = sequence_motion(name)
        np.testing.assert_array_equal(a, b)
        assert da == db
        assert a.shape == (suites.VARIANTS["small"].n_frames, 51)
        assert np.isfinite(a).all()
        assert np.abs(a[:, :2]).max() <= 1000.0  # root within the capture square
    # the subjects perform different stretches, and different bodies give different markers
    s1, _ = sequence_motion("builtin-small/S1_boxing")
    s2, _ = sequence_motion("builtin-small/S2_boxing")
    assert not np.allclose(s1, s2)


def test_full_variant_is_long():
    poses, desc = sequence_motion("builtin-full/S1_walking")
    assert poses.shape == (suites.VARIANTS["full"].n_frames, 51)
    assert np.abs(poses[:, :2]).max() <= 1000.0
    assert desc["source"] == "procedural:walking"


@needs_motions
def test_cmu_motion_from_the_shared_clips():
    for action in suites.ACTIONS:
        poses, desc = sequence_motion(f"cmu-small/S1_{action}", MOTIONS)
        assert poses.shape == (10, 51) and np.isfinite(poses).all()
        assert desc["source"] == f"cmu:{CMU_CLIPS[action]}" and len(desc["sha256"]) == 64
        assert np.abs(poses[:, :2]).max() <= 1000.0
        # feet near the floor: retargeted onto the subject's own body
        z = load_body("S1").skin(poses[:1])[0][:, 2]
        assert abs(z.min()) < 60.0


@needs_motions
def test_cmu_full_walk_is_cut_to_fit_the_capture_area():
    poses, desc = sequence_motion("cmu-full/S2_walking", MOTIONS)
    assert 60 <= len(poses) <= suites.VARIANTS["full"].n_frames
    assert desc["n_frames"] == len(poses)
    assert np.abs(poses[:, :2]).max() <= 1000.0 + 1e-6
    step = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1)
    assert step.mean() > 10.0  # it walks (60 fps: about 20 mm a frame)


def test_cmu_needs_a_motion_folder(monkeypatch, tmp_path):
    monkeypatch.delenv("MOCAP_GYM_MOTIONS", raising=False)
    with pytest.raises(ValueError, match="motions_dir"):
        get_sequence("cmu-small/S1_walking", cache_dir=tmp_path)
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "07_01.bvh").write_text("HIERARCHY\n")
    with pytest.raises(FileNotFoundError, match=r"111_37\.bvh"):
        suites.generate_suite("cmu-small", tmp_path / "cache", tmp_path / "m")
    with pytest.raises(FileNotFoundError, match=r"80_10\.bvh"):
        get_sequence("cmu-small/S2_boxing", tmp_path / "cache", tmp_path / "m")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        get_sequence("cmu-small/S2_boxing", tmp_path / "cache", tmp_path / "nowhere")
    assert not (tmp_path / "cache").exists() or not any((tmp_path / "cache").rglob("meta.json"))


# ----------------------------------------------------------------------------------- cache
@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    _gl_or_skip()
    root = tmp_path_factory.mktemp("cache")
    seq = get_sequence("builtin-small/S3_gesturing", cache_dir=root)
    return root, seq


def test_generated_on_first_use_then_read_from_the_cache(cache, monkeypatch):
    root, seq = cache
    assert seq.name == "builtin-small/S3_gesturing"
    assert Path(seq.path).parent == root / "builtin-small"
    assert len(seq) == 10 and seq.masks(0).shape == (4, 240, 320)
    poses, _ = sequence_motion(seq.name)
    np.testing.assert_array_equal(seq.poses, poses)
    np.testing.assert_array_equal(seq.initial_pose, poses[0])
    np.testing.assert_allclose(seq.markers, load_body("S3").markers(poses))
    assert 0.7 <= seq.metadata["mask_quality"]["iou_mean"] <= 0.98

    def no_regeneration(*a, **k):
        raise AssertionError("the cached sequence was regenerated")

    monkeypatch.setattr("mocap_gym.datasets.synthetic.recording.record", no_regeneration)
    again = get_sequence(seq.name, cache_dir=root)
    assert again.path == seq.path
    # nothing left behind: no temporary or partial folders
    leftovers = [p.name for p in (root / "builtin-small").iterdir() if p.is_dir()]
    assert leftovers == [Path(seq.path).name]


def test_cache_dir_from_the_environment(cache, monkeypatch):
    root, seq = cache
    monkeypatch.setenv("MOCAP_GYM_CACHE", str(root))
    monkeypatch.setattr("mocap_gym.datasets.synthetic.recording.record", None)  # must not be needed
    assert get_sequence(seq.name).path == seq.path
    assert suites.cache_root() == root


def test_a_definition_change_invalidates_the_cache(cache, monkeypatch):
    root, seq = cache
    before = suites._cached_path(seq.name, root, None)[0]
    assert before == Path(seq.path)
    monkeypatch.setattr(suites, "SUITE_VERSION", suites.SUITE_VERSION + 1)
    assert suites._cached_path(seq.name, root, None)[0] != before


def test_cli_generate_reuses_the_cache(cache, tmp_path, capsys):
    from mocap_gym.datasets.cli import main

    root, seq = cache
    out = tmp_path / "copy"
    rc = main(["generate", "--sequence", seq.name, "--cache", str(root), "--out", str(out),
               "--quiet"])  # fmt: skip
    assert rc == 0
    meta = json.loads((out / seq.name / "meta.json").read_text())
    assert meta["name"] == seq.name and meta["complete"] is True
    assert main(["generate", "--sequence", "builtin-small/S1_walkin", "--quiet"]) == 2
    assert "did you mean" in capsys.readouterr().err


def test_cli_custom_sequence(tmp_path):
    """A motion file, a rig file and a subject → a sequence (tiny: 2 frames, 160x120)."""
    _gl_or_skip()
    from mocap_gym.cameras.default import default_rig
    from mocap_gym.datasets.cli import main
    from mocap_gym.datasets.formats.disk import load_sequence
    from mocap_gym.datasets.motion import procedural_motion, write_bvh

    body = load_body("S1")
    motion = tmp_path / "box.bvh"
    write_bvh(motion, procedural_motion("boxing", body, 6, 60.0).poses, body.skeleton, fps=60.0)
    rig = tmp_path / "rig.json"
    default_rig().save(rig)
    out = tmp_path / "box_S1"
    rc = main(["generate", "--motion", str(motion), "--rig", str(rig), "--subject", "S1",
               "--out", str(out), "--frames", "2:4", "--size", "160x120", "--seed", "3",
               "--ideal-masks", "--images", "none", "--quiet"])  # fmt: skip
    assert rc == 0
    seq = load_sequence(out)
    assert len(seq) == 2 and seq.masks(0).shape == (4, 120, 160)
    assert seq.metadata["masks_from"] == "ideal"
    # missing motion file: a clear error, exit status 2
    assert main(["generate", "--motion", str(tmp_path / "nope.bvh"), "--out", str(out) + "2",
                 "--quiet"]) == 2  # fmt: skip


@pytest.mark.slow
def test_concurrent_generation_is_safe(tmp_path):
    """Two processes asking for one missing sequence: one generates, the other waits and reads."""
    import subprocess
    import sys

    code = (
        "import sys; from mocap_gym.datasets.suites import get_sequence; "
        "s = get_sequence('builtin-small/S1_boxing', cache_dir=sys.argv[1]); print(s.path)"
    )
    env = {**os.environ}
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True, env=env
        )
        for _ in range(2)
    ]
    paths = {p.communicate(timeout=300)[0].strip() for p in procs}
    assert all(p.returncode == 0 for p in procs)
    assert len(paths) == 1
    from mocap_gym.datasets.formats.disk import load_sequence

    assert len(load_sequence(paths.pop())) == 10
    assert len([p for p in (tmp_path / "builtin-small").iterdir() if p.is_dir()]) == 1


@pytest.mark.slow
@needs_motions
def test_cmu_small_sequence_generates(tmp_path):
    _gl_or_skip()
    seq = get_sequence("cmu-small/S1_walking", cache_dir=tmp_path, motions_dir=MOTIONS)
    assert len(seq) == 10
    assert seq.metadata["motion"]["source"] == "cmu:07_01.bvh"
    assert 0.6 <= seq.metadata["mask_quality"]["iou_mean"] <= 0.99


def test_generate_suite_in_parallel_matches_serial(tmp_path: Path) -> None:
    _gl_or_skip()
    par = generate_suite("builtin-small", cache_dir=tmp_path, workers=2)
    assert [s.name for s in par] == sequence_names("builtin-small")
    for name in ("builtin-small/S1_walking", "builtin-small/S3_gesturing"):
        p = next(s for s in par if s.name == name)
        s = get_sequence(name)  # the session's cache, generated in one process
        assert Path(p.path).parent == tmp_path / "builtin-small"
        np.testing.assert_array_equal(p.markers, s.markers)
        np.testing.assert_array_equal(p.poses, s.poses)
        assert all(np.array_equal(p.masks(t), s.masks(t)) for t in range(len(s)))
    with pytest.raises(ValueError, match="workers must be >= 1"):
        generate_suite("builtin-small", cache_dir=tmp_path, workers=0)
