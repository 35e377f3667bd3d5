"""Synthetic recordings: scene, compositing, real background subtraction, ground truth, safety."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gym.rendering.gl import GLUnavailableError, import_pyrender

try:  # chooses the headless GL platform before anything imports OpenGL
    import_pyrender()
except GLUnavailableError as _exc:
    pytest.skip(f"no headless GL / pyrender: {_exc}", allow_module_level=True)

from mocap_gym.body.mesh import load_body
from mocap_gym.cameras.default import default_rig
from mocap_gym.datasets.formats.disk import load_sequence
from mocap_gym.datasets.motion import procedural_motion
from mocap_gym.datasets.synthetic.recording import (
    SensorModel,
    load_ideal_masks,
    mask_quality,
    record,
)
from mocap_gym.datasets.synthetic.scene import Box, make_scene
from mocap_gym.rendering.scene_gl import SceneRenderer

W, H = 320, 240
SUBJECT = "S2"


def _poses(n: int = 4) -> np.ndarray:
    body = load_body(SUBJECT)
    return np.array(procedural_motion("walking", body, n, 60.0, radius_mm=900.0).poses)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec") / "walk"
    try:
        seq = record(_poses(), SUBJECT, default_rig(W, H), seed=7, out=out)
    except GLUnavailableError as exc:  # no EGL/OSMesa on this machine
        pytest.skip(f"no headless GL: {exc}")
    return seq


# ----------------------------------------------------------------------------------- scene
def test_scene_is_deterministic_and_seeded():
    a, b, c = make_scene(0), make_scene(0), make_scene(1)
    assert a.fingerprint() == b.fingerprint()
    np.testing.assert_array_equal(a.floor_texture, b.floor_texture)
    assert a.fingerprint() != c.fingerprint()
    assert a.floor_texture.dtype == np.uint8 and a.floor_texture.shape[2] == 3


def test_clutter_stays_off_the_capture_area():
    for item in make_scene(0).clutter:
        if isinstance(item, Box):
            reach = 0.5 * float(np.hypot(item.size[0], item.size[1]))
        else:
            reach = item.radius
        x, y = item.center
        # the footprint's bounding circle lies outside the square |x|, |y| <= 1300 mm
        assert max(abs(x), abs(y)) - reach > 1300 - 1e-9 or np.hypot(x, y) - reach > 1300 * 2**0.5


def test_background_render_is_deterministic():
    rig = default_rig(160, 120)
    try:
        with SceneRenderer(rig, make_scene(0)) as r:
            first = r.render_background()
            assert r.render_background() is first  # rendered once, kept
            r._background = None  # force a second render through the same GL state
            second = r.render_background()
    except GLUnavailableError as exc:
        pytest.skip(f"no headless GL: {exc}")
    np.testing.assert_array_equal(first.rgb, second.rgb)
    np.testing.assert_array_equal(first.depth, second.depth)
    assert first.floor.mean() > 0.2  # the floor fills much of every view
    assert (first.depth > 0).mean() > 0.9  # walls close the room: almost every pixel hits
    # the scene is textured, not flat colour
    assert first.rgb.reshape(4, -1, 3).std(axis=1).min() > 10


# ----------------------------------------------------------------------------------- masks
def test_masks_are_realistic_not_perfect_not_garbage(recorded):
    q = recorded.metadata["mask_quality"]
    assert 0.7 <= q["iou_mean"] <= 0.98, q
    assert q["precision_mean"] > 0.9  # few false positives (shadow remnants, speckle)
    ideal = np.stack([load_ideal_masks(recorded, t) for t in range(len(recorded))])
    masks = np.stack([recorded.masks(t) for t in range(len(recorded))])
    iou = mask_quality(masks, ideal)["iou"]
    assert iou.shape == (len(recorded), 4)
    np.testing.assert_allclose(iou.mean(), q["iou_mean"], atol=1e-3)
    assert not np.array_equal(masks, ideal)


def test_ground_truth_is_the_recorded_subjects(recorded):
    poses = _poses()
    np.testing.assert_array_equal(recorded.poses, poses)
    np.testing.assert_allclose(recorded.markers, load_body(SUBJECT).markers(poses))
    np.testing.assert_array_equal(recorded.initial_pose, poses[0])
    assert recorded.valid.all()
    assert recorded.subject == SUBJECT
    assert recorded.metadata["masks_from"] == "background_subtraction"


def test_silhouettes_cover_the_projected_markers(recorded):
    import cv2

    rig = recorded.rig
    for t in range(len(recorded)):
        uv = rig.project(recorded.markers[t])  # (V, 15, 2)
        ij = np.round(uv).astype(int)
        for name, masks in (("ideal", load_ideal_masks(recorded, t)), ("mask", recorded.masks(t))):
            for v in range(len(rig)):
                m = cv2.dilate(masks[v].astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
                inside = m[np.clip(ij[v, :, 1], 0, H - 1), np.clip(ij[v, :, 0], 0, W - 1)]
                # clutter may hide a few markers; most must lie on the subject
                assert inside.mean() >= (0.7 if name == "ideal" else 0.5), (name, t, v)


def test_ideal_silhouette_matches_the_pyrender_backend(recorded):
    """Same camera model as the reference renderer: where nothing occludes, the same pixels.

    The recorder draws the subject through the pinhole and warps it through the distortion
    (``distortion="warp"``, within 0.5 px of the exact camera model; docs/rendering.md), so the
    comparison uses the backend's warp mode.
    """
    from mocap_gym.rendering.pyrender_backend import PyrenderRenderer

    body = load_body(SUBJECT)
    with PyrenderRenderer(recorded.rig, body, "skinned", distortion="warp") as r:
        ref = r.render(recorded.poses[:1])[0]
    ideal = load_ideal_masks(recorded, 0)
    iou = mask_quality(ideal, ref)["iou"]
    # visible ⊆ full silhouette, and they agree in the unoccluded views
    assert (ideal & ~ref).sum() <= 0.01 * ideal.sum()
    assert np.sort(iou)[-2:].min() > 0.97, iou


def test_images_are_stored_and_show_the_scene(recorded):
    img = recorded.images(0)
    assert img.shape == (4, H, W, 3) and img.dtype == np.uint8
    assert img.std() > 20


# ----------------------------------------------------------------------------------- options
def test_ideal_masks_option_and_sensor(tmp_path):
    seq = record(_poses(2), SUBJECT, default_rig(160, 120), seed=1, out=tmp_path / "ideal",
                 ideal_masks=True, images=None, sensor=SensorModel(noise_std=0.0))  # fmt: skip
    for t in range(2):
        np.testing.assert_array_equal(seq.masks(t), load_ideal_masks(seq, t))
    assert seq.metadata["masks_from"] == "ideal"
    assert seq.metadata["mask_quality"]["iou_mean"] == 1.0
    assert not seq.has_images


def test_interrupted_recording_leaves_nothing_a_reader_accepts(tmp_path):
    out = tmp_path / "broken"

    def boom(t: int) -> None:
        if t == 1:
            raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError, match="interrupted"):
        record(_poses(3), SUBJECT, default_rig(160, 120), seed=0, out=out, on_frame=boom)
    assert not out.exists()
    with pytest.raises(ValueError, match=r"partial|missing"):
        load_sequence(out)
    with pytest.raises(ValueError, match="unfinished"):
        load_sequence(out.with_name("broken.partial"))


def test_sensor_noise_is_seeded():
    rgb = np.full((2, 8, 8, 3), 120, np.uint8)
    s = SensorModel()
    a = s.expose(rgb, np.random.default_rng(3))
    b = s.expose(rgb, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    assert 1.5 < (a.astype(float) - 120).std() < 4
    grey = SensorModel(grey=True).expose(np.random.default_rng(0).integers(0, 255, (1, 4, 4, 3),
                                                                            dtype=np.uint8),
                                         np.random.default_rng(1))  # fmt: skip
    assert (grey[..., 0] == grey[..., 1]).all()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"poses": np.zeros((3, 50))}, "51"),
        ({"subject": "S9"}, "unknown subject"),
        ({"motion_blur": 0}, "motion_blur"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_bad_input(tmp_path, kwargs, match):
    args = {"poses": _poses(2), "subject": SUBJECT, "rig": default_rig(160, 120), "seed": 0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        record(args.pop("poses"), args.pop("subject"), args.pop("rig"), out=tmp_path / "x", **args)
    assert not (tmp_path / "x").exists()


def test_mask_quality_edge_cases():
    z = np.zeros((3, 3), bool)
    o = np.ones((3, 3), bool)
    q = mask_quality(np.stack([z, o, o]), np.stack([z, o, z]))
    np.testing.assert_array_equal(q["iou"], [1.0, 1.0, 0.0])
    np.testing.assert_array_equal(q["recall"], [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(q["precision"], [1.0, 1.0, 0.0])
