"""The paper's fitness (eq. 4–5) and the XOR variant: counts vs naive, range, edge cases, properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mocap_gym.body.mesh import load_body
from mocap_gym.cameras import default_rig
from mocap_gym.fitness.silhouette import FITNESS, fitness_from_counts, naive_fitness
from mocap_gym.rendering.fast import FastRenderer
from mocap_gym.rendering.foreground import Foreground


def counts_fitness(model: np.ndarray, fg: np.ndarray) -> np.ndarray:
    """Fitness (N,) of masks (N, V, H, W) vs (V, H, W) through the counts path."""
    F = Foreground(fg)
    m = np.asarray(model, dtype=bool)
    area = m.sum(axis=(2, 3))
    overlap = (m & F.masks[None]).sum(axis=(2, 3))
    return fitness_from_counts(area, overlap, F.area).mean(axis=1)


masks_4d = arrays(np.bool_, st.tuples(st.integers(1, 3), st.integers(1, 3), st.just(6), st.just(5)))


@pytest.fixture(scope="module")
def scene():
    body = load_body("model")
    rig = default_rig(160, 120)
    return body, rig, FastRenderer(rig, body)


def test_random_masks_agree_with_naive():
    rng = np.random.default_rng(0)
    for density in (0.05, 0.3, 0.7):
        m = rng.random((7, 3, 24, 32)) < density
        f = rng.random((3, 24, 32)) < density
        np.testing.assert_allclose(counts_fitness(m, f), naive_fitness(m, f), atol=1e-12)


def test_rendered_masks_agree_with_naive(scene):
    body, rig, r = scene
    rng = np.random.default_rng(1)
    poses = np.tile(body.rest_pose(), (6, 1))
    poses[:, 3:] += rng.normal(0, 0.15, (6, 48))
    truth = poses[0].copy()
    truth[3:] += rng.normal(0, 0.1, 48)
    fg = Foreground(r.render(truth[None])[0])
    masks = r.render(poses)
    expected = naive_fitness(masks, fg.masks)
    np.testing.assert_allclose(r.fitness(poses, fg), expected, atol=1e-12)
    np.testing.assert_allclose(counts_fitness(masks, fg.masks), expected, atol=1e-12)
    assert np.all((expected > 0) & (expected < 1))


def test_zero_at_own_silhouette(scene):
    body, rig, r = scene
    rng = np.random.default_rng(2)
    poses = np.tile(body.rest_pose(), (5, 1))
    poses[:, 3:] += rng.normal(0, 0.3, (5, 48))
    for p in poses:
        fg = Foreground(r.render(p[None])[0])
        assert r.fitness(p[None], fg)[0] == 0.0
    # and not zero for a different pose
    fg = Foreground(r.render(poses[:1])[0])
    assert r.fitness(poses[1:2], fg)[0] > 0.0


def test_edge_cases():
    empty = np.zeros((1, 2, 4, 4), dtype=bool)
    full = np.ones((1, 2, 4, 4), dtype=bool)
    for m, f, want in (
        (empty, empty[0], 0.0),  # both empty: agreement
        (empty, full[0], 1.0),  # model sees nothing, mask has pixels
        (full, empty[0], 1.0),  # model has pixels, mask empty
        (full, full[0], 0.0),
    ):
        assert counts_fitness(m, f)[0] == want
        assert naive_fitness(m, f)[0] == want
    # per camera: empty model in one camera only
    m = np.ones((1, 2, 4, 4), dtype=bool)
    m[0, 1] = False
    assert counts_fitness(m, np.ones((2, 4, 4), bool))[0] == pytest.approx(0.5)


def test_fast_backend_edge_cases(scene):
    body, rig, r = scene
    v, h, w = r.image_shape
    pose = body.rest_pose()[None]
    away = pose.copy()
    away[0, :3] += 1e6
    empty_fg = Foreground(np.zeros((v, h, w), bool))
    own_fg = Foreground(r.render(pose)[0])
    assert r.fitness(away, empty_fg)[0] == 0.0  # nothing seen, nothing drawn
    assert r.fitness(away, own_fg)[0] == 1.0  # model off-screen
    assert r.fitness(pose, empty_fg)[0] == 1.0  # empty masks


def test_fitness_from_counts_validates():
    with pytest.raises(ValueError, match="same shape"):
        fitness_from_counts(np.ones((2, 3)), np.ones((2, 2)), np.ones(3))
    with pytest.raises(ValueError, match="overlap"):
        fitness_from_counts(np.array([[3]]), np.array([[4]]), np.array([10]))


@settings(max_examples=60, deadline=None)
@given(masks_4d, st.data())
def test_property_range_and_naive(m, data):
    f = data.draw(arrays(np.bool_, m.shape[1:]))
    got = counts_fitness(m, f)
    assert np.all((got >= 0.0) & (got <= 1.0))
    np.testing.assert_allclose(got, naive_fitness(m, f), atol=1e-12)
    # exactly 0 against itself
    assert np.all(counts_fitness(f[None], f) == 0.0)


@settings(max_examples=60, deadline=None)
@given(masks_4d, st.data())
def test_property_symmetry(m, data):
    """f_v(M, F) = f_v(F, M): the two terms swap roles; camera order does not matter."""
    f = data.draw(arrays(np.bool_, m.shape[1:]))
    one = m[:1]
    np.testing.assert_allclose(counts_fitness(one, f), counts_fitness(f[None], one[0]), atol=1e-12)
    perm = data.draw(st.permutations(range(m.shape[1])))
    np.testing.assert_allclose(
        counts_fitness(m[:, perm], f[perm]), counts_fitness(m, f), atol=1e-12
    )
    # the same pixel permutation applied to model and mask changes nothing
    flat_m = m.reshape(*m.shape[:2], -1)
    flat_f = f.reshape(f.shape[0], -1)
    px = data.draw(st.permutations(range(flat_f.shape[1])))
    np.testing.assert_allclose(
        counts_fitness(flat_m[..., px].reshape(m.shape), flat_f[:, px].reshape(f.shape)),
        counts_fitness(m, f),
        atol=1e-12,
    )


@settings(max_examples=60, deadline=None)
@given(masks_4d, st.data())
def test_property_monotone_outside_model(m, data):
    """Adding foreground pixels outside M never lowers f; it raises it where M and F overlap.

    (|F ∧ ¬M| / 2|F| grows with |F| at fixed overlap O exactly when O > 0; a camera whose mask
    goes from empty to non-empty is the documented edge case and is excluded.)
    """
    f = data.draw(arrays(np.bool_, m.shape[1:]))
    one = m[:1]
    extra = data.draw(arrays(np.bool_, f.shape)) & ~one[0] & ~f  # new pixels, outside M
    f2 = f | extra
    before, after = counts_fitness(one, f)[0], counts_fitness(one, f2)[0]
    v = len(f)
    nonempty = f.reshape(v, -1).any(axis=1)
    added = extra.reshape(v, -1).any(axis=1)
    overlap = (one[0] & f).reshape(v, -1).any(axis=1)
    if np.all(nonempty | ~added):
        assert after >= before - 1e-12
        if np.any(added & overlap):
            assert after > before


@settings(max_examples=40, deadline=None)
@given(masks_4d)
def test_property_equal_masks_swap_invariant(m):
    """Swapping two candidates with equal masks, or duplicating one, gives the same values."""
    f = m[0, :, ::-1, :].copy()
    dup = np.concatenate([m, m[:1]])
    got = counts_fitness(dup, f)
    assert got[-1] == got[0]
    np.testing.assert_array_equal(counts_fitness(m[::-1], f), counts_fitness(m, f)[::-1])


def test_xor_kind_agrees_with_naive_pixels():
    """kind="xor": (|M ∧ ¬F| + |F ∧ ¬M|) / (W·H) per view, mean over views, from the counts."""
    rng = np.random.default_rng(3)
    m = rng.random((5, 3, 24, 32)) < 0.3
    f = rng.random((3, 24, 32)) < 0.3
    F = Foreground(f)
    area, overlap = m.sum(axis=(2, 3)), (m & f[None]).sum(axis=(2, 3))
    got = fitness_from_counts(area, overlap, F.area, kind="xor", image_area=24 * 32).mean(axis=1)
    np.testing.assert_allclose(got, naive_fitness(m, f, kind="xor"), atol=1e-15)
    by_hand = ((m & ~f[None]).sum(axis=(2, 3)) + (f[None] & ~m).sum(axis=(2, 3))) / (24 * 32)
    np.testing.assert_allclose(got, by_hand.mean(axis=1), atol=1e-15)


def test_renderer_fitness_kinds(scene):
    body, rig, r = scene
    poses = np.tile(body.rest_pose(), (3, 1))
    poses[1:, 3:] += np.random.default_rng(4).normal(0, 0.2, (2, 48))
    masks = r.render(poses)
    fg = Foreground(masks[0])
    for kind in ("silhouette", "xor"):
        np.testing.assert_allclose(
            r.fitness(poses, fg, kind=kind), naive_fitness(masks, masks[0], kind=kind), atol=1e-12
        )
    assert r.fitness(poses[:1], fg, kind="xor")[0] == 0.0


def test_fitness_kind_errors():
    assert set(FITNESS) == {"silhouette", "xor"}
    one = np.ones((1, 1))
    with pytest.raises(ValueError, match=r"unknown fitness kind 'iou'.*'silhouette', 'xor'"):
        fitness_from_counts(one, one, [1], kind="iou")
    with pytest.raises(ValueError, match="image_area"):
        fitness_from_counts(one, one, [1], kind="xor")
    with pytest.raises(ValueError, match="image_area"):
        fitness_from_counts(one * 5, one, [1], kind="xor", image_area=4)
    with pytest.raises(ValueError, match="unknown fitness kind"):
        naive_fitness(np.zeros((1, 1, 2, 2)), np.zeros((1, 2, 2)), kind="iou")


def test_foreground_is_exported_by_rendering():
    import mocap_gym.rendering as rendering

    assert rendering.Foreground is Foreground
    assert not hasattr(__import__("mocap_gym.fitness").fitness, "Foreground")
