"""The fast backend: exact coverage, counts == render, batch consistency, bad input, registry."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gym.body.mesh import load_body
from mocap_gym.cameras import Camera, CameraRig, default_rig
from mocap_gym.fitness.silhouette import fitness_from_counts
from mocap_gym.rendering import backends, make_renderer
from mocap_gym.rendering._reference import Cv2HullRenderer, exact_part_masks
from mocap_gym.rendering.fast import FastRenderer
from mocap_gym.rendering.foreground import Foreground


def iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per (candidate, camera) IoU of (N, V, H, W) masks."""
    union = (a | b).sum(axis=(2, 3))
    return np.where(union > 0, (a & b).sum(axis=(2, 3)) / np.maximum(union, 1), 1.0)


def random_poses(body, n: int, seed: int, angle: float = 0.3, shift: float = 300.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    poses = np.tile(body.rest_pose(), (n, 1))
    poses[:, 3:] += rng.normal(0.0, angle, (n, poses.shape[1] - 3))
    poses[:, :3] += rng.normal(0.0, shift, (n, 3))
    return poses


@pytest.fixture(scope="module")
def body():
    return load_body("model")


@pytest.fixture(scope="module", params=[(640, 480), (320, 240)], ids=["640", "320"])
def rig(request):
    return default_rig(*request.param)


@pytest.fixture(scope="module")
def fast(rig, body):
    return FastRenderer(rig, body)


def test_registry(body):
    assert "fast" in backends() and "pyrender" in backends()
    assert isinstance(make_renderer("fast", default_rig(160, 120), body), FastRenderer)
    with pytest.raises(ValueError, match="available"):
        make_renderer("nope", default_rig(160, 120), body)
    with pytest.raises(ValueError, match=r"unknown geometry 'mesh'.*\['parts', 'skinned'\]"):
        make_renderer("fast", default_rig(160, 120), body, geometry="mesh")


def test_exact_hulls_match_reference_pixel_for_pixel(rig, body):
    """tolerance_mm=0 draws the full hulls: identical to an exact centre-sampling rasteriser."""
    poses = random_poses(body, 3, seed=1)
    exact = FastRenderer(rig, body, tolerance_mm=0.0).render(poses)
    ref = exact_part_masks(rig, body, poses)
    # boundary ties (a pixel centre exactly on an edge) are measure zero for random poses
    assert (exact ^ ref).sum(axis=(2, 3)).max() <= 2
    assert iou(exact, ref).min() > 0.9995


def test_default_decimated_hulls_iou(rig, fast, body):
    poses = random_poses(body, 4, seed=2)
    m = fast.render(poses)
    ref = exact_part_masks(rig, body, poses)
    i = iou(m, ref)
    assert i.mean() >= 0.995 and i.min() >= 0.99, i
    # an inner approximation: (almost) never outside the exact silhouette
    assert (m & ~ref).sum() <= 0.001 * ref.sum()


def test_cv2_baseline_is_close(rig, body):
    poses = random_poses(body, 2, seed=3)
    ref = exact_part_masks(rig, body, poses)
    assert iou(Cv2HullRenderer(rig, body).render(poses), ref).mean() > 0.97


def test_counts_equal_render(rig, fast, body):
    poses = random_poses(body, 8, seed=4)
    fg = Foreground(fast.render(random_poses(body, 1, seed=5, angle=0.1, shift=50.0))[0])
    masks = fast.render(poses)
    c = fast.counts(poses, fg)
    assert c.shape == (8, len(rig), 2) and c.dtype == np.int64
    np.testing.assert_array_equal(c[..., 0], masks.sum(axis=(2, 3)))
    np.testing.assert_array_equal(c[..., 1], (masks & fg.masks[None]).sum(axis=(2, 3)))
    f = fast.fitness(poses, fg)
    np.testing.assert_allclose(
        f, fitness_from_counts(c[..., 0], c[..., 1], fg.area).mean(axis=1), rtol=0, atol=1e-15
    )


def test_batch_consistency(fast, body):
    poses = random_poses(body, 64, seed=6)
    fg = Foreground(fast.render(poses[:1])[0])
    batch = fast.counts(poses, fg)
    single = np.stack([fast.counts(p[None], fg)[0] for p in poses[[0, 17, 63]]])
    np.testing.assert_array_equal(batch[[0, 17, 63]], single)
    # reversing the batch order (other walk start caches) changes nothing
    np.testing.assert_array_equal(fast.counts(poses[::-1], fg)[::-1], batch)
    np.testing.assert_array_equal(fast.render(poses[5:6])[0], fast.render(poses)[5])


def test_fk_matches_skeleton(fast, body):
    poses = random_poses(body, 16, seed=7, angle=1.0)
    rot, pos = fast.forward(poses)
    rot_ref, pos_ref = body.forward(poses)
    np.testing.assert_allclose(rot, rot_ref, atol=1e-12)
    np.testing.assert_allclose(pos, pos_ref, atol=1e-9)


def test_rest_pose_area_scales_with_resolution(body):
    pose = body.rest_pose()[None]
    a640 = FastRenderer(default_rig(640, 480), body).render(pose).sum(axis=(2, 3))
    a320 = FastRenderer(default_rig(320, 240), body).render(pose).sum(axis=(2, 3))
    assert np.all(a640 > 3000)
    np.testing.assert_allclose(a640 / a320, 4.0, rtol=0.03)


def test_outside_the_image_and_behind_the_camera(body):
    rig = default_rig(160, 120)
    r = FastRenderer(rig, body)
    fg = Foreground(r.render(body.rest_pose()[None])[0])
    far = body.rest_pose()
    far[:3] += [1e6, 0.0, 0.0]  # 1 km away to the side: out of every image
    assert r.render(far[None]).sum() == 0
    c = r.counts(far[None], fg)
    assert np.all(c == 0)
    assert np.allclose(r.fitness(far[None], fg), 1.0)
    # the root at a camera centre: parts at depth <= near are dropped there, the rest is drawn
    at_cam = body.rest_pose()
    at_cam[:3] = rig.centers[0]
    m = r.render(at_cam[None])
    assert m.dtype == np.bool_ and m.shape == (1, len(rig), 120, 160)
    assert np.isfinite(r.fitness(at_cam[None], fg)).all()


def test_part_straddling_near_plane_is_dropped(body):
    """A camera right in front of the pelvis: parts crossing its near plane are not drawn."""
    cam = Camera.look_at(
        (0.0, -150.0, 950.0), (0.0, 0.0, 950.0), name="close", width=160, height=120, fc=100.0
    )
    far = Camera.look_at(
        (0.0, -4000.0, 950.0), (0.0, 0.0, 950.0), name="far", width=160, height=120, fc=100.0
    )
    rig = CameraRig((cam, far))
    pose = body.rest_pose()[None]
    r = FastRenderer(rig, body, near=200.0)
    m = r.render(pose)
    ref = exact_part_masks(rig, body, pose, near=200.0)
    assert iou(m, ref).min() > 0.98
    assert m[0, 1].sum() > 0


def test_distortion_is_applied(body):
    """The same rig without distortion gives a visibly different silhouette."""
    rig = default_rig(320, 240)
    flat = CameraRig(tuple(c.replace(kc=np.zeros(5)) for c in rig))
    pose = random_poses(body, 1, seed=8, angle=0.2, shift=800.0)
    a = FastRenderer(rig, body, tolerance_mm=0.0).render(pose)
    b = FastRenderer(flat, body, tolerance_mm=0.0).render(pose)
    assert (a ^ b).sum() > 50
    assert iou(a, exact_part_masks(rig, body, pose)).min() > 0.999


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((2, 50)),
        np.zeros((2, 3, 51)),
        "x",
    ],
)
def test_bad_pose_shapes(fast, bad):
    with pytest.raises(ValueError, match=r"51|float"):
        fast.render(bad)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_poses(fast, body, value):
    poses = np.tile(body.rest_pose(), (3, 1))
    poses[1, 7] = value
    fg = Foreground(np.zeros(fast.image_shape, dtype=bool))
    for call in (fast.render, lambda p: fast.counts(p, fg), lambda p: fast.fitness(p, fg)):
        with pytest.raises(ValueError, match="finite"):
            call(poses)


def test_bad_foreground(fast, body):
    v, h, w = fast.image_shape
    with pytest.raises(ValueError, match="does not match"):
        fast.counts(body.rest_pose()[None], Foreground(np.zeros((v, h + 1, w), dtype=bool)))
    with pytest.raises(ValueError, match="Foreground"):
        fast.counts(body.rest_pose()[None], np.zeros((v, h, w), dtype=bool))


def test_bad_arguments(body):
    rig = default_rig(160, 120)
    with pytest.raises(ValueError, match="tolerance_mm"):
        FastRenderer(rig, body, tolerance_mm=-1.0)
    with pytest.raises(ValueError, match="near"):
        FastRenderer(rig, body, near=0.0)
