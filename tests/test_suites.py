"""The suites: names and versions, real-motion windows, noise levels, cache keys, CLI, bad input."""

from __future__ import annotations

import json
import os
import zlib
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

MOTIONS = Path(
    os.environ.get("MOCAP_GYM_MOTIONS")
    or Path(__file__).resolve().parents[2] / "shared" / "motions"
)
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
    names = suite_names()
    current = ["builtin-small", "builtin-full", "procedural-small", "procedural-full"]
    assert names[:4] == current and "cmu-small" in names
    assert {"builtin-v1-small", "builtin-v1-full", "builtin-v2-small", "cmu-v1-small"} <= set(names)
    for s in names:
        seqs = sequence_names(s)
        assert len(seqs) == 9 and len(set(seqs)) == 9
        assert all(n.startswith(s + "/") for n in seqs)
    assert "builtin-small@exact/S1_walking" in sequence_names("builtin-small@exact")
    assert split_name("cmu-full/S3_gesturing")[:3] == ("cmu", "S3", "gesturing")
    assert split_name("builtin-small/S2_boxing")[3].n_frames == 60


def test_unversioned_names_mean_the_current_version():
    n = suites.parse_name("builtin-small/S1_walking")
    assert n.family.name == "builtin-v4" and n.family.motion == "asset" and n.family.hinges
    assert n.noise.name == "lab" and n.canonical == "builtin-v4-small/S1_walking"
    assert (n.variant.width, n.variant.height, n.variant.n_frames) == (320, 240, 60)
    assert n.family.clips["gesturing"] == "143_25.bvh"
    v3 = suites.parse_name("builtin-v3-small/S1_walking")  # version 3 stays as it was
    assert v3.family.clips["gesturing"] == "111_37.bvh" and v3.family.hinges
    assert {k: v for k, v in v3.family.clips.items() if k != "gesturing"} == {
        k: v for k, v in n.family.clips.items() if k != "gesturing"
    }
    v2 = suites.parse_name("builtin-v2-small/S1_walking")  # version 2 stays as it was
    assert not v2.family.hinges and (v2.variant.width, v2.variant.height) == (192, 144)
    assert suites.parse_name("cmu-small/S1_walking").family.name == "cmu-v4"
    assert suites.parse_name("cmu-v3-small/S1_walking").family.clips == v3.family.clips
    assert suites.parse_name("procedural-full/S2_boxing").family.motion == "procedural"
    v1 = suites.parse_name("builtin-v1-small/S1_walking")
    assert (v1.family.motion, v1.noise.name, v1.variant.n_frames) == ("procedural", "bgsub-v1", 10)
    # version 1 keeps its seeds: CRC-32 of the unversioned name, as before version 2
    assert v1.seed == zlib.crc32(b"builtin/S1_walking")
    assert suites.parse_name("builtin-small@exact/S1_walking").canonical == (
        "builtin-v4-small@exact/S1_walking"
    )
    # the default level is not spelled in the canonical name
    assert suites.parse_name("builtin-v1-small@bgsub-v1/S1_walking").canonical == (
        "builtin-v1-small/S1_walking"
    )


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("builtin-small/S1_walkin", "did you mean 'builtin-small/S1_walking'"),
        ("builtin-smal/S2_boxing", "did you mean 'builtin-small'"),
        ("builtin-tiny/S2_boxing", r"VARIANT in \['small', 'full'\]"),
        (
            "builtin-v9-small/S2_boxing",
            "builtin has no version 9; its versions are v1, v2, v3, v4",
        ),
        ("cmu-v5-full/S2_boxing", r"cmu has no version 5; its versions are v1, v2, v3, v4 "),
        ("cmu-small/s3_gesturing", "did you mean 'cmu-small/S3_gesturing'"),
        (
            "builtin-small@noisy/S1_walking",
            r"expected one of \['exact', 'lab', 'bgsub-v1', 'harsh'\]",
        ),
        ("builtin-small@/S1_walking", "must be followed by a noise level"),
        ("builtin-small", "SUITE\\[@NOISE\\]/SUBJECT_ACTION"),
    ],
)
def test_unknown_names_list_the_valid_ones(name, match):
    with pytest.raises(ValueError, match=match):
        get_sequence(name)


def test_unknown_suite():
    with pytest.raises(ValueError, match="did you mean 'builtin-small'"):
        sequence_names("builtin-smal")
    with pytest.raises(ValueError, match="unknown mask noise level 'x'"):
        sequence_names("builtin-small@x")


def test_the_resolver_takes_noise_levels():
    from mocap_gym.datasets.resolver import expand_sequence

    refs, problem = expand_sequence("builtin-small@harsh")
    assert problem is None and len(refs) == 9
    assert refs[0] == (
        "builtin-small@harsh/S1_walking",
        "S1_walking",
        "suite:builtin-small@harsh/S1_walking",
    )
    refs, problem = expand_sequence("builtin-small@nope/S1_walking")
    assert refs == [] and "unknown mask noise level 'nope'" in problem


# ----------------------------------------------------------------------------------- motion
@pytest.mark.parametrize("suite", ["builtin-v1-small", "builtin-small", "procedural-small"])
def test_ground_truth_is_deterministic(suite):
    for name in sequence_names(suite):
        a, da = sequence_motion(name)
        b, db = sequence_motion(name)
        np.testing.assert_array_equal(a, b)
        assert da == db
        assert a.shape == (suites.parse_name(name).variant.n_frames, 51)
        assert np.isfinite(a).all()
        assert np.abs(a[:, :2]).max() <= 1000.0  # root within the capture square
    # the subjects perform different stretches, and different bodies give different markers
    s1, _ = sequence_motion(f"{suite}/S1_boxing")
    s2, _ = sequence_motion(f"{suite}/S2_boxing")
    assert not np.allclose(s1, s2)


def test_v1_windows_are_fixed_fractions():
    for subject, frac in (("S1", 0.15), ("S2", 0.5), ("S3", 0.85)):
        _, desc = sequence_motion(f"builtin-v1-small/{subject}_gesturing")
        start = round(frac * (240 - 10))  # 4 s of procedural gesturing at 60 fps, 10 frames
        assert desc["frames"] == [start, start + 10]


def test_real_motion_windows_have_maximal_motion_energy():
    """S1's window is the clip's most energetic 60 frames; S2 and S3 keep half a window away
    from the earlier windows wherever the clip has another window with 80 % of that energy."""
    from mocap_gym.datasets.motion.cmu_asset import load_cmu_motion
    from mocap_gym.datasets.motion.windows import motion_energy, window_scores

    for action in suites.ACTIONS:
        chosen = []
        for subject in suites.SUBJECT_NAMES:
            poses, desc = sequence_motion(f"builtin-v2-small/{subject}_{action}")
            a, b = desc["frames"]
            assert b - a == 60 == len(poses)
            clip = load_cmu_motion(subject, suites.V3_CMU_CLIPS[action])
            np.testing.assert_allclose(  # the window's poses, up to turning and centring
                poses[:, 6:], clip[a:b, 6:], atol=1e-9
            )
            scores = window_scores(motion_energy(load_body(subject).markers(clip)), 60)
            far = np.array([all(abs(s - c) >= 30 for c in chosen) for s in range(len(scores))])
            strong = scores >= 0.8 * scores.max()
            if not chosen:
                assert a == int(np.argmax(scores))
            elif (far & strong).any():
                assert far[a] and scores[a] == scores[far & strong].max()
            chosen.append(a)
        if action != "gesturing":  # a walk and a boxing bout have room for three subjects
            assert len(set(chosen)) == 3 and min(abs(chosen[1] - chosen[0]), 99) >= 30


def test_full_variant_takes_the_whole_clip():
    from mocap_gym.datasets.motion.cmu_asset import load_cmu_motion

    poses, desc = sequence_motion("builtin-full/S1_boxing")
    assert len(poses) == len(load_cmu_motion("S1", "80_10.bvh")) == 387
    wave, desc = sequence_motion("builtin-full/S3_gesturing")
    assert len(wave) == len(load_cmu_motion("S3", "143_25.bvh")) == 329
    walk, desc = sequence_motion("builtin-full/S2_walking")
    assert 90 <= len(walk) <= len(load_cmu_motion("S2", "07_01.bvh"))
    assert np.abs(walk[:, :2]).max() <= 1000.0 + 1e-6
    step = np.linalg.norm(np.diff(walk[:, :2], axis=0), axis=1)
    assert step.mean() > 10.0  # it walks (60 fps: about 20 mm a frame)
    # on the diagonal: the walk's net displacement runs along x = y
    d = walk[-1, :2] - walk[0, :2]
    assert abs(abs(d[0]) - abs(d[1])) < 0.1 * np.linalg.norm(d)


def test_old_full_variant_is_long():
    poses, desc = sequence_motion("builtin-v1-full/S1_walking")
    assert poses.shape == (120, 51)
    assert np.abs(poses[:, :2]).max() <= 1000.0
    assert desc["source"] == "procedural:walking"


@needs_motions
def test_version_3_turns_elbows_and_knees_into_the_models_hinges():
    """builtin-v3 = version 2's windows with every elbow and knee a hinge (the axis of Table 1's
    1-DOF joints), the markers of eq. 20 kept; so the 39-DOF model can reach the true pose."""
    from mocap_gym.body.layouts import get_layout
    from mocap_gym.body.skeleton import JOINTS

    lay = get_layout("39")
    for name in ("S2_gesturing", "S3_boxing"):
        v2, d2 = sequence_motion(f"builtin-v2-small/{name}")
        v3, d3 = sequence_motion(f"builtin-v3-small/{name}")
        assert d3["frames"] == d2["frames"] and d3["joints"] == "elbows and knees as hinges"
        ang = v3[:, 3:].reshape(len(v3), 16, 3)
        for joint, axis in (("LElbow", 1), ("RElbow", 1), ("LKnee", 0), ("RKnee", 0)):
            off = np.delete(ang[:, JOINTS.index(joint)], axis, axis=1)
            assert np.abs(off).max() < 1e-12, joint
        body = load_body(name[:2])
        m2, m3 = body.markers(v2), body.markers(v3)
        assert np.linalg.norm(m3 - m2, axis=2).mean() < 1.5  # mm: joint positions kept

        # the true pose as a 39-DOF run reaches it (other DOF held at frame 0's values)
        def reach(poses, body=body):
            held = np.repeat(poses[:1], len(poses), axis=0)
            held[:, lay.index] = poses[:, lay.index]
            return np.linalg.norm(body.markers(held) - body.markers(poses), axis=2).mean()

        assert reach(v3) < 1.0 < reach(v2)


def test_version_4_gestures_with_143_25_and_keeps_version_3s_other_sequences():
    """builtin-v4 = version 3 with gesturing from CMU 143_25 (both arms wave), its windows by
    the same energy rule; walking and boxing are version 3's, pose for pose."""
    from mocap_gym.datasets.motion.cmu_asset import load_cmu_motion
    from mocap_gym.datasets.motion.windows import motion_energy, window_scores

    for subject in suites.SUBJECT_NAMES:
        for action in ("walking", "boxing"):
            v3, d3 = sequence_motion(f"builtin-v3-small/{subject}_{action}")
            v4, d4 = sequence_motion(f"builtin-small/{subject}_{action}")
            np.testing.assert_array_equal(v3, v4)
            assert d3 == d4
        v3, d3 = sequence_motion(f"builtin-v3-small/{subject}_gesturing")
        v4, d4 = sequence_motion(f"builtin-small/{subject}_gesturing")
        assert (d3["source"], d4["source"]) == ("cmu:111_37.bvh", "cmu:143_25.bvh")
        assert d4["joints"] == "elbows and knees as hinges" and len(v4) == 60
        body = load_body(subject)
        scores = window_scores(
            motion_energy(body.markers(load_cmu_motion(subject, "143_25.bvh"))), 60
        )
        if subject == "S1":
            assert d4["frames"][0] == int(np.argmax(scores))
        assert scores[d4["frames"][0]] >= 0.8 * scores.max()
        # holding the start pose still is far off on every version-4 wave (version 3: 14-21 mm)
        m = body.markers(v4)
        assert np.linalg.norm(m - m[:1], axis=2).mean() > 50.0


def test_cmu_motion_from_the_shared_clips():
    for action in suites.ACTIONS:
        poses, desc = sequence_motion(f"cmu-v1-small/S1_{action}", MOTIONS)
        assert poses.shape == (10, 51) and np.isfinite(poses).all()
        assert desc["source"] == f"cmu:{suites.V3_CMU_CLIPS[action]}"
        assert len(desc["sha256"]) == 64
        assert np.abs(poses[:, :2]).max() <= 1000.0
        # feet near the floor: retargeted onto the subject's own body
        z = load_body("S1").skin(poses[:1])[0][:, 2]
        assert abs(z.min()) < 60.0


@needs_motions
def test_cmu_full_walk_is_cut_to_fit_the_capture_area():
    poses, desc = sequence_motion("cmu-v1-full/S2_walking", MOTIONS)
    assert 60 <= len(poses) <= 120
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
    with pytest.raises(FileNotFoundError, match=r"143_25\.bvh"):
        suites.generate_suite("cmu-small", tmp_path / "cache", tmp_path / "m")
    with pytest.raises(FileNotFoundError, match=r"111_37\.bvh"):
        suites.generate_suite("cmu-v3-small", tmp_path / "cache", tmp_path / "m")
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
    seq = get_sequence("builtin-v1-small/S3_gesturing", cache_dir=root)
    return root, seq


def test_generated_on_first_use_then_read_from_the_cache(cache, monkeypatch):
    root, seq = cache
    assert seq.name == "builtin-v1-small/S3_gesturing"
    assert Path(seq.path).parent == root / "builtin-v1-small"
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
    leftovers = [p.name for p in (root / "builtin-v1-small").iterdir() if p.is_dir()]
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


def test_the_cache_key_ignores_the_sign_of_zero():
    """A rebuilt motion asset may turn 1e-16 into -1e-16 (another CPU's math library): the
    sequence's data are the same, and so is its cache entry."""
    n = suites.parse_name("builtin-v3-small/S1_walking")
    poses, desc = sequence_motion(n.canonical)
    flipped = np.where(np.abs(poses) < 1e-9, -1e-15, poses)
    assert suites._key(n, poses, desc) == suites._key(n, flipped, desc)
    assert suites._key(n, poses, desc) != suites._key(n, poses + 1e-3, desc)


def test_versions_and_noise_levels_have_their_own_cache_entries(tmp_path):
    paths = {
        suites._cached_path(n, tmp_path, None)[0]
        for n in (
            "builtin-v1-small/S1_walking",
            "builtin-v2-small/S1_walking",
            "builtin-v3-small/S1_walking",
            "builtin-v4-small/S1_walking",  # the same motion as v3's: its own entry all the same
            "procedural-small/S1_walking",
            *(f"builtin-small@{lv}/S1_walking" for lv in ("exact", "bgsub-v1", "harsh")),
        )
    }
    assert len(paths) == 8
    # an unversioned name and its versioned one share the entry (the same data)
    a = suites._cached_path("builtin-small/S1_walking", tmp_path, None)[0]
    assert a == suites._cached_path("builtin-v4-small@lab/S1_walking", tmp_path, None)[0]
    assert a.parent.name == "builtin-v4-small"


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
    # --out onto a copy already there: one line, status 2, before generating anything
    rc = main(["generate", "--sequence", seq.name, "--cache", str(root), "--out", str(out),
               "--quiet"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and "already exists" in err and "--overwrite" in err
    assert len(err.strip().splitlines()) == 1


def test_cli_info_shows_mask_quality(cache, monkeypatch, capsys):
    from mocap_gym.datasets.cli import main

    root, seq = cache
    monkeypatch.setenv("MOCAP_GYM_CACHE", str(root))
    assert main(["info", seq.name]) == 0
    out = capsys.readouterr().out
    assert "IoU mean/worst" in out and seq.name in out
    assert main(["info", seq.name, "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["frames"] == 10 and 0.7 <= row["iou_min"] <= row["iou_mean"] < 1.0
    assert row["recall_min"] <= row["recall_mean"] <= 1.0
    assert main(["info", "builtin-small@loud"]) == 2
    assert "expected one of ['exact'" in capsys.readouterr().err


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
    assert seq.metadata["motion"]["joints"] == "hinges"  # the default, as the v3 suites
    # missing motion file, unknown noise level: a clear error, exit status 2
    assert main(["generate", "--motion", str(tmp_path / "nope.bvh"), "--out", str(out) + "2",
                 "--quiet"]) == 2  # fmt: skip
    assert main(["generate", "--motion", str(motion), "--out", str(out) + "3", "--noise",
                 "loud", "--quiet"]) == 2  # fmt: skip


@pytest.mark.slow
def test_concurrent_generation_is_safe(tmp_path):
    """Two processes asking for one missing sequence: one generates, the other waits and reads."""
    import subprocess
    import sys

    code = (
        "import sys; from mocap_gym.datasets.suites import get_sequence; "
        "s = get_sequence('builtin-v1-small/S1_boxing', cache_dir=sys.argv[1]); print(s.path)"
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
    assert len([p for p in (tmp_path / "builtin-v1-small").iterdir() if p.is_dir()]) == 1


@pytest.mark.slow
@needs_motions
def test_cmu_small_sequence_generates(tmp_path):
    _gl_or_skip()
    seq = get_sequence("cmu-v1-small/S1_walking", cache_dir=tmp_path, motions_dir=MOTIONS)
    assert len(seq) == 10
    assert seq.metadata["motion"]["source"] == "cmu:07_01.bvh"
    assert 0.6 <= seq.metadata["mask_quality"]["iou_mean"] <= 0.99


def test_generate_suite_in_parallel_matches_serial(tmp_path: Path) -> None:
    _gl_or_skip()
    par = generate_suite("builtin-v1-small", cache_dir=tmp_path, workers=2)
    assert [s.name for s in par] == sequence_names("builtin-v1-small")
    for name in ("builtin-v1-small/S1_walking", "builtin-v1-small/S3_gesturing"):
        p = next(s for s in par if s.name == name)
        s = get_sequence(name)  # the session's cache, generated in one process
        assert Path(p.path).parent == tmp_path / "builtin-v1-small"
        np.testing.assert_array_equal(p.markers, s.markers)
        np.testing.assert_array_equal(p.poses, s.poses)
        assert all(np.array_equal(p.masks(t), s.masks(t)) for t in range(len(s)))
    with pytest.raises(ValueError, match="workers must be >= 1"):
        generate_suite("builtin-v1-small", cache_dir=tmp_path, workers=0)


@needs_motions
def test_cmu_suite_reads_the_same_motion_as_the_shipped_asset():
    """cmu-small retargets the user's clips; builtin-small ships them as float32."""
    for name in ("S1_walking", "S2_gesturing", "S3_boxing", "v3/S2_gesturing"):
        version, _, name = name.rpartition("/")
        a, da = sequence_motion(f"builtin{'-' + version if version else ''}-small/{name}")
        b, db = sequence_motion(f"cmu{'-' + version if version else ''}-small/{name}", MOTIONS)
        assert da["frames"] == db["frames"] and da["sha256"] == db["sha256"]
        np.testing.assert_allclose(a, b, atol=2e-3)  # mm / rad: float32 rounding


def test_exact_masks_and_their_quality(tmp_path):
    """The small real-motion suite at the exact level: 60 frames, masks = exact silhouettes."""
    _gl_or_skip()
    from mocap_gym.datasets.synthetic.noise import sequence_mask_quality

    seq = get_sequence("builtin-small@exact/S3_boxing", cache_dir=tmp_path)
    assert len(seq) == 60 and seq.masks(0).shape == (4, 240, 320)
    assert seq.metadata["noise"] == "exact" and seq.metadata["masks_from"] == "ideal"
    q = sequence_mask_quality(seq)
    assert q["frames"] == 60
    assert q["iou_min"] == q["precision_min"] == q["recall_min"] == 1.0
    from mocap_gym_testkit import make_toy_sequence

    toy = make_toy_sequence(2)
    with pytest.raises(ValueError, match="no exact silhouettes"):
        sequence_mask_quality(toy)


@pytest.mark.slow
def test_noise_levels_order_the_mask_quality(tmp_path):
    """exact > lab > harsh in IoU on one sequence; lab's errors are balanced."""
    _gl_or_skip()
    from mocap_gym.datasets.synthetic.noise import sequence_mask_quality

    q = {
        lv: sequence_mask_quality(get_sequence(f"builtin-small@{lv}/S1_walking", tmp_path))
        for lv in ("exact", "lab", "harsh")
    }
    assert q["exact"]["iou_mean"] == 1.0
    assert 0.8 <= q["lab"]["iou_mean"] < 1.0
    assert q["harsh"]["iou_mean"] < q["lab"]["iou_mean"] - 0.1
    assert abs(q["lab"]["precision_mean"] - q["lab"]["recall_mean"]) < 0.05
