"""Motion: BVH / ASF-AMC readers, retargeting of real CMU clips, resampling, procedural motion."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocap_gym.body.mesh import load_body
from mocap_gym.body.skeleton import JOINT_INDEX, euler_zyx
from mocap_gym.datasets.motion import (
    MotionSequence,
    load_clip,
    load_motion,
    procedural_motion,
    reduce_poses,
    resample_poses,
    write_bvh,
)
from mocap_gym.datasets.motion.asf_amc import parse_amc, parse_asf, read_asf_amc
from mocap_gym.datasets.motion.bvh import parse_bvh, poses_from_skeleton_bvh, read_bvh
from mocap_gym.datasets.motion.procedural import (
    GAIT_KEY_POINTS,
    PERIODS,
    gait_curve,
)
from mocap_gym.datasets.motion.retarget import lowest_foot_point, retarget_clip

MOTIONS = Path(__file__).resolve().parents[2] / "shared" / "motions"
CLIPS = {"07_01.bvh": 317, "80_10.bvh": 774, "111_37.bvh": 325, "143_25.bvh": 659}
needs_clips = pytest.mark.skipif(
    not all((MOTIONS / f).is_file() for f in CLIPS),
    reason=f"CMU clips not found in {MOTIONS} (the shared/ folder beside the repository)",
)


@pytest.fixture(scope="module")
def body():
    return load_body("model")


@pytest.fixture(scope="module")
def retargeted(body):
    out = {}
    for name in CLIPS:
        clip = load_clip(MOTIONS / name).subset(slice(1, None))  # drop the added T-pose
        out[name] = (clip, retarget_clip(clip, body))
    return out


# ----------------------------------------------------------------------------- real clips


@needs_clips
@pytest.mark.parametrize(("name", "frames"), list(CLIPS.items()))
def test_reads_cmu_clips(name, frames):
    bvh = read_bvh(MOTIONS / name)
    assert bvh.n_frames == frames
    assert len(bvh.names) == 31 and bvh.frames.shape == (frames, 96)
    assert bvh.channels[0] == (
        "Xposition",
        "Yposition",
        "Zposition",
        "Zrotation",
        "Yrotation",
        "Xrotation",
    )
    assert bvh.fps == pytest.approx(120.0, rel=1e-4)


@needs_clips
@pytest.mark.parametrize("name", list(CLIPS))
def test_retarget_plausible_and_continuous(name, body, retargeted):
    clip, res = retargeted[name]
    poses = res.full_poses
    assert poses.shape == (CLIPS[name] - 1, 51) and np.all(np.isfinite(poses))
    m = body.markers(poses)
    head = m[:, 2, 2]
    rest_head = body.marker_rest[2, 2]
    assert np.all(head > 0.85 * rest_head) and np.all(head < 1.05 * rest_head)
    low = lowest_foot_point(body, poses)
    assert abs(np.percentile(low, 5)) < 1e-6  # the floor convention
    assert low.min() > -40.0 and np.median(low) < 30.0  # feet near the floor
    ankles = m[:, [11, 14], 2]
    assert ankles.min() > 40.0 and np.median(ankles.min(1)) < 110.0
    # continuity after unwrapping: no step above 0.75 rad a frame at 120 fps
    assert np.abs(np.diff(poses[:, 3:], axis=0)).max() < 0.75
    assert np.abs(np.diff(poses[:, :3], axis=0)).max() < 60.0  # mm per 1/120 s
    # limbs: upper-arm direction equals the CMU one (world, our axes)
    _, pos = clip.forward()
    pos = pos @ clip.to_world.T
    cmu = pos[:, clip.index("LeftForeArm")] - pos[:, clip.index("LeftArm")]
    ours = m[:, 4] - m[:, 3]
    cos = (
        np.einsum("ta,ta->t", cmu, ours)
        / np.linalg.norm(cmu, axis=1)
        / np.linalg.norm(ours, axis=1)
    )
    assert np.median(cos) > 0.995


@needs_clips
def test_walking_clip_travels_and_boxing_glitches_repaired(body, retargeted):
    _, walk = retargeted["07_01.bvh"]
    travel = np.linalg.norm(walk.full_poses[-1, :2] - walk.full_poses[0, :2])
    assert travel > 2000.0
    _, box = retargeted["80_10.bvh"]
    lw = 3 + 3 * JOINT_INDEX["LWrist"]
    assert np.abs(np.diff(box.full_poses[:, lw : lw + 3], axis=0)).max() < 0.75


@needs_clips
def test_reduced_layouts_close_to_full(body, retargeted):
    for name in CLIPS:
        _, res = retargeted[name]
        m51 = body.markers(res.full_poses)
        for layout, bound in (("39", 5.0), ("28", 30.0)):
            red = reduce_poses(res.full_poses, body, layout)
            err = np.linalg.norm(body.markers(red) - m51, axis=-1).mean()
            assert err < bound, (name, layout, err)
            # better than zeroing the dropped angles
            from mocap_gym.body.layouts import get_layout

            naive = get_layout(layout).project(res.full_poses)
            assert err < np.linalg.norm(body.markers(naive) - m51, axis=-1).mean()


@needs_clips
def test_load_motion_cmu(body):
    seq = load_motion(MOTIONS / "07_01.bvh", body, fps=60, layout="39")
    assert isinstance(seq, MotionSequence)
    assert seq.fps == 60 and seq.layout == "39" and seq.meta["dropped_tpose"]
    assert seq.n_frames == 158  # 316 frames at 120 fps span 2.625 s
    assert seq.layout_vectors().shape == (158, 39)
    assert 1200 < seq.meta["source_height_mm"] < 2000


# ----------------------------------------------------------------------------- BVH files


def test_bvh_round_trip(tmp_path, body):
    seq = procedural_motion("boxing", body, 30, fps=30.0)
    path = write_bvh(tmp_path / "box.bvh", seq.poses, body.skeleton, fps=30.0)
    bvh = read_bvh(path)
    assert bvh.n_frames == 30 and bvh.fps == pytest.approx(30.0)
    back = poses_from_skeleton_bvh(bvh, body.skeleton)
    np.testing.assert_allclose(body.markers(back), body.markers(seq.poses), atol=1e-3)
    rot_a, _ = body.forward(back)
    rot_b, _ = body.forward(seq.poses)
    np.testing.assert_allclose(rot_a, rot_b, atol=1e-6)
    again = load_motion(path, body)
    assert again.meta == {"retargeted": False} and again.fps == 30.0
    np.testing.assert_allclose(body.markers(again.poses), body.markers(seq.poses), atol=1e-3)


_SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Leg
  {
    OFFSET 0 -10 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 -10 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.1
1 2 3 0 0 0 90 0 0
1 2 3 0 0 90 0 0 0
"""


def test_bvh_channel_orders():
    clip = parse_bvh(_SMALL, "small.bvh").to_clip(unit_mm=1.0)
    _, pos = clip.forward()
    np.testing.assert_allclose(pos[:, 0], [[1, 2, 3], [1, 2, 3]])
    np.testing.assert_allclose(pos[:, 1], [[1, -8, 3], [1, 2, -7]], atol=1e-12)
    # frame 0: Leg Xrotation 90 turns the end site (0, -10, 0) to (0, 0, -10)
    np.testing.assert_allclose(clip.local_rotations[0, 1] @ [0, -10, 0], [0, 0, -10], atol=1e-12)
    # frame 1: the Hips' Xrotation (its third channel, order Z Y X) is 90
    np.testing.assert_allclose(clip.local_rotations[1, 0], euler_zyx(np.deg2rad([90, 0, 0])))
    assert clip.fps == pytest.approx(10.0)


@pytest.mark.parametrize(
    ("text", "line", "what"),
    [
        (_SMALL.split("MOTION")[0], None, "MOTION"),
        (_SMALL.replace("1 2 3 0 0 90 0 0 0", "1 2 3 0 0 90 0 0"), 20, "8 values, expected 9"),
        (_SMALL.replace("1 2 3 0 0 90 0 0 0", "1 2 3 0 0 90 0 x 0"), 20, "non-numeric"),
        (_SMALL.replace("Frames: 2", "Frames: 3"), None, "Frames: 3"),
        (_SMALL.replace("Frames: 2", "Frames: 1"), None, "Frames: 1"),
        (_SMALL[: _SMALL.index("  JOINT Leg")], None, "truncated"),
        (_SMALL.replace("CHANNELS 3 Xrotation", "CHANNELS 4 Xrotation"), 9, "4 channels"),
        (
            _SMALL.replace("OFFSET 0 -10 0\n    CHANNELS", "OFFSET 0 a 0\n    CHANNELS"),
            8,
            "non-numeric",
        ),
    ],
)
def test_bvh_malformed(tmp_path, text, line, what):
    p = tmp_path / "bad.bvh"
    p.write_text(text)
    with pytest.raises(ValueError, match=what) as info:
        read_bvh(p)
    msg = str(info.value)
    assert msg.startswith(f"{p}:")
    if line is not None:
        assert msg.startswith(f"{p}:{line}:")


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
  end
  begin
     id 2
     name ltibia
     direction 0 -1 0
     length 8
     axis 0 0 0 XYZ
    dof rx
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


def test_asf_amc_known_poses(tmp_path):
    (tmp_path / "t.asf").write_text(_ASF)
    (tmp_path / "t.amc").write_text(_AMC)
    clip = read_asf_amc(tmp_path / "t.asf", tmp_path / "t.amc")
    assert clip.names == ("Hips", "LeftUpLeg", "LeftLeg")
    assert clip.unit_mm == pytest.approx(25.4 / 0.45)
    rot, pos = clip.forward()
    # frame 0: rest, femur hangs down 10, tibia starts at its end
    np.testing.assert_allclose(pos[0], [[1, 2, 3], [1, 2, 3], [1, -8, 3]], atol=1e-9)
    # frame 1: root Rz(90); femur rx=90 about its axis frame's x (= world y after Rz 90):
    # C M C^-1 = rotation of 90° about world y, which leaves (0, -1, 0) unchanged; the knee
    # flexes 90° about world x (tibia: identity axis) so the shin points along -z then the
    # root's Rz(90) acts on everything.
    rz = euler_zyx(np.deg2rad([0, 0, 90]))
    ry = euler_zyx(np.deg2rad([0, 90, 0]))
    rx = euler_zyx(np.deg2rad([90, 0, 0]))
    np.testing.assert_allclose(rot[1, 1], rz @ ry, atol=1e-12)
    knee = np.array([1, 2, 3]) + rz @ ry @ [0, -10, 0]
    np.testing.assert_allclose(pos[1, 2], knee, atol=1e-9)
    np.testing.assert_allclose(rot[1, 2], rz @ ry @ rx, atol=1e-12)
    ankle = knee + rot[1, 2] @ (clip.end_sites[2])
    np.testing.assert_allclose(ankle, knee + rz @ ry @ [0, 0, -8], atol=1e-9)


def test_amc_malformed(tmp_path):
    asf = parse_asf(_ASF, "t.asf")
    with pytest.raises(ValueError, match=r"t.amc:10: bone 'ltibia' has 2 values, expected 1"):
        parse_amc(_AMC.replace("ltibia 90", "ltibia 90 1"), asf, "t.amc")
    with pytest.raises(ValueError, match=r"t.amc:5.*non-numeric"):
        parse_amc(_AMC.replace("lfemur 0 0 0", "lfemur 0 q 0"), asf, "t.amc")
    with pytest.raises(ValueError, match=r"t.amc:7: frame number 3 out of sequence"):
        parse_amc(_AMC.replace("\n2\n", "\n3\n"), asf, "t.amc")
    with pytest.raises(ValueError, match="not in the ASF"):
        parse_amc(_AMC.replace("ltibia 0", "lradius 0"), asf, "t.amc")


# ----------------------------------------------------------------------------- resampling


def test_resample_halves_and_keeps_rotations(body):
    seq = procedural_motion("walking", body, 121, fps=120.0)
    half = resample_poses(seq.poses, 120.0, 60.0)
    assert half.shape == (61, 51)
    np.testing.assert_allclose(body.markers(half), body.markers(seq.poses[::2]), atol=1e-6)
    up = resample_poses(seq.poses, 120.0, 240.0)
    assert up.shape == (241, 51)
    assert np.abs(np.diff(up[:, 3:], axis=0)).max() < 0.1
    mid = body.markers(up[1::2])
    ends = 0.5 * (body.markers(seq.poses[:-1]) + body.markers(seq.poses[1:]))
    assert np.abs(mid - ends).max() < 5.0  # slerp midpoints lie between the frames


def test_resample_keeps_wrapped_angles_continuous():
    poses = np.zeros((5, 51))
    poses[:, 3 + 2] = np.deg2rad([170, 175, 180, 185, 190])  # root yaw through ±π
    out = resample_poses(poses, 10.0, 20.0)
    np.testing.assert_allclose(out[:, 5], np.deg2rad(np.arange(170, 190.1, 2.5)), atol=1e-9)


# ----------------------------------------------------------------------------- procedural


def test_gait_curves_match_published_key_points():
    for name, pts in GAIT_KEY_POINTS.items():
        pts = np.array(pts)
        assert np.abs(gait_curve(name, pts[:, 0] / 100.0) - pts[:, 1]).max() < 2.0
    knee = gait_curve("knee_flexion", np.linspace(0, 1, 201))
    assert 55 <= knee.max() <= 65 and 0 <= knee.min() <= 10


@pytest.mark.parametrize("kind", ["walking", "gesturing", "boxing"])
def test_procedural_deterministic_periodic_grounded(kind, body):
    fps = 60.0
    period = PERIODS[kind]
    n = round(2 * period * fps) + 1
    a = procedural_motion(kind, body, n, fps=fps).poses
    b = procedural_motion(kind, body, n, fps=fps).poses
    np.testing.assert_array_equal(a, b)
    k = round(period * fps)
    if abs(k / fps - period) < 1e-9:
        cols = slice(6, None) if kind == "walking" else slice(None)  # walking moves along a path
        np.testing.assert_allclose(a[k:, cols], a[: n - k, cols], atol=1e-6)
    low = lowest_foot_point(body, a)
    assert low.min() > -5.0 and np.median(low) < 15.0
    m = body.markers(a)
    assert np.abs(m[..., :2]).max() < 1500.0  # inside the capture volume
    assert np.abs(np.diff(a[:, 3:], axis=0)).max() < 0.5  # rad per 1/60 s (punches are fast)
    rng_seq = procedural_motion(kind, body, n, fps=fps, rng=np.random.default_rng(1)).poses
    assert not np.allclose(rng_seq, a)


def test_walking_knee_flexion_and_bob(body):
    seq = procedural_motion("walking", body, 133, fps=120.0)  # 1.1 s: one stride
    knee = np.rad2deg(seq.poses[:, 3 + 3 * JOINT_INDEX["LKnee"]])
    assert 55 <= knee.max() <= 65 and 0 <= knee.min() <= 10
    hip = -np.rad2deg(seq.poses[:, 3 + 3 * JOINT_INDEX["LHip"]])
    assert 28 <= hip.max() <= 36 and -13 <= hip.min() <= -7
    bob = seq.poses[:, 2].max() - seq.poses[:, 2].min()
    assert 20.0 < bob < 60.0
    # the knee bends backwards: in swing the ankle is behind (+Y in the body frame) the knee
    _, pos = body.forward(seq.poses)
    rot, _ = body.forward(seq.poses)
    i = int(0.73 * 132)
    rel = rot[i, 0].T @ (pos[i, JOINT_INDEX["LAnkle"]] - pos[i, JOINT_INDEX["LKnee"]])
    assert rel[1] > 50.0


def test_gesturing_hand_above_shoulder(body):
    a = procedural_motion("gesturing", body, 240, fps=60.0).poses
    m = body.markers(a)
    assert (m[60:180, 8, 2] > m[60:180, 6, 2] + 150).all()  # right wrist up while waving
    assert np.ptp(m[60:180, 8, 0]) > 100  # and waving side to side
    assert np.allclose(m[:, 5], m[:1, 5], atol=25)  # the left hand stays down


def test_motion_sequence_validation(body):
    with pytest.raises(ValueError, match="51"):
        MotionSequence(np.zeros((3, 50)), 60.0)
    with pytest.raises(ValueError, match="fps"):
        MotionSequence(np.zeros((3, 51)), 0.0)
    with pytest.raises(ValueError, match="unknown procedural"):
        procedural_motion("dance", body, 10)
    with pytest.raises(ValueError, match="unknown motion file type"):
        load_motion(Path(__file__), body)
