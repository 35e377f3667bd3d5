"""Property tests of mocap_gym.cameras: depth, rigid-motion invariance, scaling, rays, and the
compiled distortion twin (the example-based tests are in ``test_cameras.py``)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocap_gym.cameras import CameraRig

from mocap_gym_testkit import points_near_origin, random_camera, random_rotation

# ---------------------------------------------------------------- properties

finite = st.floats(-1500, 1500, allow_nan=False, allow_infinity=False)
seeds = st.integers(0, 2**32 - 1)


@settings(max_examples=40, deadline=None)
@given(seed=seeds, xy=st.tuples(finite, finite), z=st.floats(1.0, 1e5))
def test_points_in_front_have_positive_depth(seed: int, xy: tuple[float, float], z: float) -> None:
    cam = random_camera(np.random.default_rng(seed))
    pc = np.array([xy[0], xy[1], z])
    world = cam.R.T @ (pc - cam.T)  # the point at camera-frame pc
    uv, depth = cam.project_with_depth(world[None])
    assert depth[0] > 0
    assert depth[0] == pytest.approx(z, rel=1e-9, abs=1e-6)
    assert np.all(np.isfinite(uv))


@settings(max_examples=40, deadline=None)
@given(seed=seeds, shift=st.tuples(finite, finite, finite))
def test_rig_projection_invariant_to_rigid_world_motion(
    seed: int, shift: tuple[float, float, float]
) -> None:
    rng = np.random.default_rng(seed)
    rig = CameraRig(tuple(random_camera(rng, f"c{i}", skew=True) for i in range(3)))
    pts = points_near_origin(rng, 30).reshape(3, 10, 3)
    Q, t = random_rotation(rng), np.array(shift)
    moved = CameraRig(tuple(c.replace(R=c.R @ Q.T, T=c.T - c.R @ Q.T @ t) for c in rig))
    uv, depth = rig.project_with_depth(pts)
    uv2, depth2 = moved.project_with_depth(pts @ Q.T + t)
    np.testing.assert_allclose(uv2, uv, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(depth2, depth, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(moved.centers, rig.centers @ Q.T + t, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(seed=seeds, w=st.integers(16, 4000), h=st.integers(16, 4000))
def test_scaled_property(seed: int, w: int, h: int) -> None:
    rng = np.random.default_rng(seed)
    cam = random_camera(rng, skew=True)
    pts = points_near_origin(rng, 20)
    s = np.array([w / cam.width, h / cam.height])
    np.testing.assert_allclose(
        cam.scaled(w, h).project(pts), (cam.project(pts) + 0.5) * s - 0.5, rtol=1e-9, atol=1e-6
    )


@settings(max_examples=30, deadline=None)
@given(seed=seeds)
def test_rays_invert_projection(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cam = random_camera(rng, skew=True)
    pts = points_near_origin(rng, 20)
    uv = cam.project(pts)
    origin, d = cam.rays(uv)
    np.testing.assert_allclose(origin, cam.center, atol=1e-6)
    # the world point lies on its ray
    along = np.einsum("pi,pi->p", pts - origin, d)
    np.testing.assert_allclose(origin + along[:, None] * d, pts, atol=1e-3)


@settings(max_examples=30, deadline=None)
@given(
    kc=st.lists(st.floats(-0.4, 0.4), min_size=5, max_size=5),
    alpha=st.floats(-0.05, 0.05),
    seed=st.integers(0, 2**32 - 1),
)
def test_compiled_distortion_twin_equals_numpy(kc, alpha, seed) -> None:
    """The one compiled copy of Bouguet's model (used by the rig and the fast backend)."""
    from mocap_gym.cameras._kernels import distort_kernel
    from mocap_gym.cameras.camera import distort_project

    rng = np.random.default_rng(seed)
    x, y = rng.uniform(-0.6, 0.6, (2, 64))
    fc, cc, kc_arr = np.array([590.0, 585.0]), np.array([320.0, 241.0]), np.array(kc)
    u, v = np.empty(64), np.empty(64)
    distort_kernel(x, y, fc, cc, alpha, kc_arr, u, v)
    ref_u, ref_v = distort_project(x, y, np.ones(64), fc, cc, np.asarray(alpha), kc_arr)
    np.testing.assert_allclose(u, ref_u, rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(v, ref_v, rtol=1e-13, atol=1e-9)
