"""The fast backend's counts and fitness stay what they were, and nothing one renderer caches
serves another.

``tests/data/fast_counts_30e69b0.npz`` holds counts ``|M|``, ``|M ∧ F|`` (N, V, 2) and fitness
values (N,) computed by the code of main at commit 30e69b0 (``FastRenderer(default_rig(w, h),
load_body("model"), geometry).counts(poses, Foreground(synthetic_fg))`` and
``mocap_gym.fitness.candidate_fitness`` of them) for its 24 stored poses: 8 near the standing
pose, 8 wild (every angle uniform in ±π), 8 far from the origin (partly or wholly outside the
images, some behind cameras), against :func:`synthetic_fg` below; for both geometries at 640×480
and 320×240. The kernels were reworked for speed after that commit; the counts must not move
(they are integers) and the fitness must be the same float to the bit.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mocap_gym.body.mesh import load_body
from mocap_gym.cameras import CameraRig, default_rig
from mocap_gym.fitness import candidate_fitness
from mocap_gym.rendering.fast import FastRenderer
from mocap_gym.rendering.foreground import Foreground

PINNED = Path(__file__).parent / "data" / "fast_counts_30e69b0.npz"
SIZES = [(640, 480), (320, 240)]


def synthetic_fg(h: int, w: int, v: int) -> np.ndarray:
    """A foreground drawn without any renderer: an upright ellipse and a bar per camera."""
    yy, xx = np.mgrid[0:h, 0:w]
    m = ((xx - w * (0.45 + 0.03 * v)) / (0.12 * w)) ** 2 + ((yy - 0.5 * h) / (0.35 * h)) ** 2 <= 1.0
    m |= (np.abs(yy - 0.3 * h) < 0.03 * h) & (np.abs(xx - 0.5 * w) < 0.2 * w)
    return m


def foreground(rig) -> Foreground:
    cam = rig.cameras[0]
    return Foreground(np.stack([synthetic_fg(cam.height, cam.width, v) for v in range(len(rig))]))


def _score(counts, fg, kind="silhouette"):
    """The fitness of counts as the problem layer defines it (eq. 4-5, mocap_gym.fitness)."""
    _, h, w = fg.shape
    return candidate_fitness(counts, fg.area, kind=kind, image_area=float(h * w))


@pytest.fixture(scope="module")
def pinned():
    with np.load(PINNED) as data:
        return {k: data[k] for k in data.files}


@pytest.fixture(scope="module")
def body():
    return load_body("model")


@pytest.mark.parametrize("size", SIZES, ids=["640", "320"])
@pytest.mark.parametrize("geometry", ["parts", "skinned"])
def test_counts_and_fitness_pinned_to_30e69b0(pinned, body, geometry, size):
    rig = default_rig(*size)
    fg = foreground(rig)
    r = FastRenderer(rig, body, geometry)
    poses = pinned["poses"]
    expected = pinned[f"counts_{geometry}_{size[0]}"]
    np.testing.assert_array_equal(r.counts(poses, fg), expected)
    # every pose on its own and in another order: no state carried from one candidate to the next
    np.testing.assert_array_equal(r.counts(poses[::-1], fg), expected[::-1])
    np.testing.assert_array_equal(np.concatenate([r.counts(p[None], fg) for p in poses]), expected)
    fit = pinned[f"fitness_{geometry}_{size[0]}"]
    # bit for bit: the fused kernel path and the numpy path give the same float64
    assert r.fitness(poses, fg).tobytes() == fit.tobytes()
    assert _score(r.counts(poses, fg), fg).tobytes() == fit.tobytes()


def _rig_with(rig, n_cams: int, width: int | None = None) -> CameraRig:
    cams = [rig.cameras[i % len(rig)] for i in range(n_cams)]
    cams = [replace(c, name=f"c{i}", width=width or c.width) for i, c in enumerate(cams)]
    return CameraRig(tuple(cams))


@pytest.mark.parametrize("n_cams", [4, 3, 8, 9])
@pytest.mark.parametrize("geometry", ["parts", "skinned"])
def test_fitness_is_candidate_fitness_bit_for_bit(body, geometry, n_cams):
    """``FastRenderer.fitness`` (eq. 4-5 in the kernel) equals counts + fitness_from_counts + the
    mean over cameras, also with 8 or more cameras (numpy's mean then sums pairwise), empty
    foregrounds and silhouettes outside every image."""
    rig = _rig_with(default_rig(320, 240), n_cams)
    r = FastRenderer(rig, body, geometry)
    rng = np.random.default_rng(7)
    poses = np.tile(body.rest_pose(), (13, 1))
    poses[:, 3:] += rng.normal(0.0, 0.2, (13, 48))
    poses[:, :3] += rng.normal(0.0, 100.0, (13, 3))
    poses[3, :3] = [1e5, 0.0, 0.0]  # |M| = 0 everywhere
    fg_masks = r.render(poses[:1] + 0.01)[0]
    fg_masks[1] = False  # |F| = 0 in one camera
    fg = Foreground(fg_masks)
    for batch in (poses, poses[:1], poses[:0], poses[3:4], np.asfortranarray(poses)):
        got = r.fitness(batch, fg)
        want = _score(r.counts(batch, fg), fg)
        assert got.shape == (len(batch),)
        assert got.tobytes() == want.tobytes()
    assert r.fitness(poses[3:4], fg)[0] == (n_cams - 1) / n_cams  # f_v = 1, but 0 where |F| = 0
    # the xor fitness is not fused: the base class's path
    assert r.fitness(poses, fg, "xor").tobytes() == _score(r.counts(poses, fg), fg, "xor").tobytes()


@pytest.mark.parametrize("geometry", ["parts", "skinned"])
def test_fitness_bad_input(body, geometry):
    r = FastRenderer(default_rig(320, 240), body, geometry)
    fg = foreground(default_rig(320, 240))
    poses = np.tile(body.rest_pose(), (3, 1))
    bad = poses.copy()
    bad[1, 5] = np.nan
    with pytest.raises(ValueError, match="finite; row 1 column 5"):
        r.fitness(bad, fg)
    with pytest.raises(ValueError, match="shape"):
        r.fitness(poses[:, :50], fg)
    with pytest.raises(ValueError, match="does not match the rig"):
        r.fitness(poses, foreground(default_rig(640, 480)))
    with pytest.raises(ValueError, match="Foreground"):
        r.fitness(poses, np.zeros((4, 240, 320), bool))
    np.testing.assert_array_equal(r.fitness(poses[0], fg), r.fitness(poses[:1], fg))  # (51,)


def test_caches_never_serve_another_body_or_rig():
    """Renderers of different bodies, rigs and geometries used in turn from one process give
    what a fresh renderer gives (the walk's start cache, hull tables and scratch are per
    renderer or per call)."""
    rigs = [default_rig(320, 240), default_rig(640, 480)]
    shift = np.array([40.0, -25.0, -600.0])
    moved = [replace(c, T=np.asarray(c.T) + shift) for c in rigs[0].cameras]
    rigs.append(CameraRig(tuple(moved)))
    bodies = [load_body("model"), load_body("S3")]
    specs = [(b, k, g) for b in range(2) for k in range(3) for g in ("parts", "skinned")]
    live = {s: FastRenderer(rigs[s[1]], bodies[s[0]], s[2]) for s in specs}
    fgs = {k: foreground(rig) for k, rig in enumerate(rigs)}
    rng = np.random.default_rng(3)
    for it in range(3):
        for s in specs[:: 1 if it % 2 == 0 else -1]:
            b, k, g = s
            poses = np.tile(bodies[b].rest_pose(), (6, 1))
            poses[:, 3:] += rng.normal(0.0, 0.3, (6, 48))
            poses[:, :3] += rng.normal(0.0, 200.0, (6, 3))
            fresh = FastRenderer(rigs[k], bodies[b], g)
            np.testing.assert_array_equal(
                live[s].counts(poses, fgs[k]), fresh.counts(poses, fgs[k])
            )
            fresh = FastRenderer(rigs[k], bodies[b], g)
            assert (
                live[s].fitness(poses, fgs[k]).tobytes() == fresh.fitness(poses, fgs[k]).tobytes()
            )


@pytest.mark.parametrize("geometry", ["parts", "skinned"])
def test_silhouettes_wider_than_the_image(body, geometry):
    """A body close to a camera, wider than its image: the image is a window of a wider one with
    the same camera model (pixel-centre coverage does not depend on the image's extent), so the
    masks are the wider image's middle columns, and the counts are the masks' sums. (Before
    this test, the skinned kernel put a crossing right of the image into the next row's first
    column, and past its buffer on the last row: 22 of these 1,600 masks were wrong.)
    """
    narrow = default_rig(320, 240)
    wide = CameraRig(
        tuple(
            replace(c, width=480, cc=np.asarray(c.cc) + np.array([80.0, 0.0]))
            for c in narrow.cameras
        )
    )
    rn, rw = FastRenderer(narrow, body, geometry), FastRenderer(wide, body, geometry)
    rng = np.random.default_rng(5)
    n = 400
    poses = np.tile(body.rest_pose(), (n, 1))
    poses[:, 3:] += rng.normal(0.0, 0.2, (n, 48))
    c0 = np.asarray(narrow.centers)[0]
    toward = -c0 / np.linalg.norm(c0)  # 0.4-0.8 m in front of camera 0, towards the rig's middle
    poses[:, :3] = c0 + toward * rng.uniform(400, 800, (n, 1)) + rng.normal(0, 150, (n, 3))
    mn, mw = rn.render(poses), rw.render(poses)
    np.testing.assert_array_equal(mn, mw[..., 80:400])
    assert mw[:, 0, :, :80].any() and mw[:, 0, :, 400:].any()  # beyond both edges
    fg = Foreground(np.ones((4, 240, 320), bool))
    c = rn.counts(poses, fg)
    np.testing.assert_array_equal(c[..., 0], mn.sum(axis=(2, 3)))
    np.testing.assert_array_equal(c[..., 1], mn.sum(axis=(2, 3)))


@pytest.mark.parametrize("geometry", ["parts", "skinned"])
def test_projections_beyond_int64(body, geometry):
    """Parts a few centimetres in front of a camera but hundreds of metres to the side project
    beyond ±2^63 pixels (Bouguet's polynomial): their rows were converted to int undefined, and
    30e69b0's kernel scanned past its buffers (a segfault on these poses). They cover nothing."""
    rig = default_rig(320, 240)
    rot, shift = np.asarray(rig.R[0]), np.asarray(rig.T[0])
    poses = np.tile(body.rest_pose(), (8, 1))
    sides = [(5e5, 40.0), (-5e5, 40.0), (2e6, 300.0), (-3e6, 900.0), (1e7, 1e3), (5e5, -300.0)]
    sides += [(3e5, 20.0), (-1e6, 60.0)]
    for k, (x, z) in enumerate(sides):  # root at camera-0 coordinates (x, 0.3 x, z)
        poses[k, :3] = rot.T @ (np.array([x, 0.3 * x, z]) - shift)
    r = FastRenderer(rig, body, geometry)
    c = r.counts(poses, Foreground(np.ones((4, 240, 320), bool)))
    np.testing.assert_array_equal(c[:, 0], 0)
    np.testing.assert_array_equal(c[..., 0], r.render(poses).sum(axis=(2, 3)))


def test_threads_and_pickling(body):
    """Renderers used from several threads at once (each thread its own scratch) and pickled
    (the per-thread scratch is not) give what one thread gives."""
    import pickle
    from concurrent.futures import ThreadPoolExecutor

    rig = default_rig(320, 240)
    fg = foreground(rig)
    rng = np.random.default_rng(13)
    batches = []
    for _ in range(8):
        poses = np.tile(body.rest_pose(), (9, 1))
        poses[:, 3:] += rng.normal(0.0, 0.3, (9, 48))
        batches.append(poses)
    for geometry in ("parts", "skinned"):
        r = FastRenderer(rig, body, geometry)
        want = [r.counts(p, fg) for p in batches]
        with ThreadPoolExecutor(4) as pool:
            got = list(pool.map(lambda p, r=r: r.counts(p, fg), batches * 4))
        for k, c in enumerate(got):
            np.testing.assert_array_equal(c, want[k % len(batches)])
        copy = pickle.loads(pickle.dumps(r))
        np.testing.assert_array_equal(copy.counts(batches[0], fg), want[0])
