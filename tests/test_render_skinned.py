"""The fast backend's "skinned" geometry: the decimated skinned mesh rasterised by winding number.

Independent reference: the numpy skinning of the decimated mesh (``BodyModel.skin_lod``), the
camera model's own point projection (``CameraRig.project``) and a brute-force rasteriser that
covers a pixel when its centre lies inside some projected front-facing triangle. Small images
(160x120) keep it quick; the fidelity against pyrender's full mesh is in
tests/test_render_pyrender.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gym.body import mesh as body_mesh
from mocap_gym.body.mesh import BodyModel, SubjectShape, load_body
from mocap_gym.body.skeleton import JOINT_INDEX
from mocap_gym.cameras import default_rig, look_at
from mocap_gym.cameras.rig import CameraRig
from mocap_gym.rendering import make_renderer
from mocap_gym.rendering.fast import mesh_edges
from mocap_gym.rendering.foreground import Foreground


def triangles_raster(rig, body, pose: np.ndarray, near: float = 10.0) -> np.ndarray:
    """(V, H, W) union of the front-facing projected triangles of the skinned decimated mesh."""
    verts = body.skin_lod(pose[None])[0]
    faces = body.lod_mesh.faces
    out = np.zeros((len(rig), rig[0].height, rig[0].width), dtype=bool)
    for v, cam in enumerate(rig):
        uv, depth = cam.project_with_depth(verts)
        a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
        centre = -cam.R.T @ cam.T
        front = np.einsum("fa,fa->f", np.cross(b - a, c - a), centre - a) > 0
        front &= (depth[faces] > near).all(axis=1)
        tri = uv[faces[front]]  # (F, 3, 2)
        lo = np.maximum(np.floor(tri.min(axis=(0, 1))).astype(int), 0)
        hi = np.minimum(np.ceil(tri.max(axis=(0, 1))).astype(int), [cam.width - 1, cam.height - 1])
        if np.any(hi < lo):
            continue
        uu, vv = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
        px = np.stack([uu.ravel(), vv.ravel()], axis=1).astype(float)
        covered = np.zeros(len(px), dtype=bool)
        for chunk in np.array_split(tri, max(1, len(tri) // 200)):
            p0, p1, p2 = chunk[:, 0, None], chunk[:, 1, None], chunk[:, 2, None]

            def side(p, q, px=px):  # (F, pixels) cross product of (q - p) and (pixel - p)
                return (q[..., 0] - p[..., 0]) * (px[None, :, 1] - p[..., 1]) - (
                    q[..., 1] - p[..., 1]
                ) * (px[None, :, 0] - p[..., 0])

            s0, s1, s2 = side(p0, p1), side(p1, p2), side(p2, p0)
            inside = ((s0 >= 0) & (s1 >= 0) & (s2 >= 0)) | ((s0 <= 0) & (s1 <= 0) & (s2 <= 0))
            covered |= inside.any(axis=0)
        out[v, lo[1] : hi[1] + 1, lo[0] : hi[0] + 1] = covered.reshape(uu.shape)
    return out


def random_poses(body, n: int, seed: int, angle: float = 0.4) -> np.ndarray:
    """The rest pose, then n - 1 poses with N(0, angle) rad on every rotation."""
    rng = np.random.default_rng(seed)
    poses = np.tile(body.rest_pose(), (n, 1))
    poses[1:, 3:] += rng.normal(0.0, angle, (n - 1, poses.shape[1] - 3))
    return poses


@pytest.fixture(scope="module")
def body():
    return load_body("model")


@pytest.fixture(scope="module")
def rig():
    return default_rig(160, 120)


@pytest.fixture(scope="module")
def skinned(rig, body):
    return make_renderer("fast", rig, body, geometry="skinned")


def test_matches_the_projected_triangles(rig, body, skinned):
    """Winding-number spans == brute-force union of projected front triangles, to tie pixels."""
    poses = random_poses(body, 3, seed=4)
    got = skinned.render(poses)
    for n, pose in enumerate(poses):
        ref = triangles_raster(rig, body, pose)
        assert ref.sum(axis=(1, 2)).min() > 300  # the body is seen by every camera
        # a pixel centre exactly on an edge is a tie: measure zero for random poses
        assert (got[n] ^ ref).sum(axis=(1, 2)).max() <= 2


def test_counts_equal_render_and_batch(rig, body, skinned):
    poses = random_poses(body, 4, seed=5)
    masks = skinned.render(poses)
    fg = Foreground(masks[1] | np.roll(masks[2], 3, axis=2))
    counts = skinned.counts(poses, fg)
    np.testing.assert_array_equal(counts[..., 0], masks.sum(axis=(2, 3)))
    np.testing.assert_array_equal(counts[..., 1], (masks & fg.masks[None]).sum(axis=(2, 3)))
    one = np.concatenate([skinned.counts(p[None], fg) for p in poses])
    np.testing.assert_array_equal(one, counts)


def test_bends_where_rigid_parts_cannot(rig, body, skinned):
    """A bent elbow: the skinned geometry follows the skinned mesh much closer than the hulls."""
    pose = body.rest_pose()
    for joint in ("LElbow", "RElbow", "LKnee"):
        pose[3 + 3 * JOINT_INDEX[joint] : 6 + 3 * JOINT_INDEX[joint]] = 1.0
    ref = triangles_raster(rig, body, pose)
    sk = skinned.render(pose[None])[0]
    parts = make_renderer("fast", rig, body).render(pose[None])[0]
    score = lambda m: (m & ref).sum() / (m | ref).sum()  # noqa: E731
    assert score(sk) > 0.995
    assert score(parts) < score(sk) - 0.03


def test_outside_the_image_and_near_plane(body):
    """Far outside the view: zero area. A near plane cutting the body: those faces dropped."""
    rig = default_rig(160, 120)
    r = make_renderer("fast", rig, body, geometry="skinned")
    far = body.rest_pose()
    far[:3] += [1e5, 0.0, 0.0]
    assert r.counts(far[None], Foreground(np.ones(r.image_shape)))[..., 0].max() == 0
    chest = body.skin_lod(body.rest_pose()[None])[0].mean(axis=0)
    cam = look_at(
        chest + np.array([0.0, -700.0, 0.0]), chest + np.array([0.0, 1000.0, 0.0]),
        name="inside", width=160, height=120, fc=(80.0, 80.0),
    )  # fmt: skip
    close = CameraRig((cam,))
    whole = make_renderer("fast", close, body, geometry="skinned").render(body.rest_pose()[None])
    near = make_renderer("fast", close, body, geometry="skinned", near=650.0)
    got = near.render(body.rest_pose()[None])[0]
    ref = triangles_raster(close, body, body.rest_pose(), near=650.0)
    assert 0 < ref.sum() < 0.9 * whole.sum()  # the plane cuts the body
    assert (got ^ ref).sum() <= 2


def test_unknown_geometry_lists_the_valid_ones(rig, body):
    with pytest.raises(ValueError, match=r"'parts', 'skinned'"):
        make_renderer("fast", rig, body, geometry="segments")


def test_asset_without_the_decimated_mesh_says_how_to_rebuild(rig, monkeypatch):
    full = body_mesh._asset()
    lean = {k: v for k, v in full.items() if not k.startswith("lod_")}
    monkeypatch.setattr(body_mesh, "_asset", lambda: lean)
    old = BodyModel(SubjectShape("old asset"))
    make_renderer("fast", rig, old)  # parts need nothing new
    with pytest.raises(ValueError, match=r"python -m mocap_gym\.body\.build_asset"):
        make_renderer("fast", rig, old, geometry="skinned")


def test_mesh_edges_rejects_open_meshes():
    tetra = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    assert mesh_edges(tetra).shape == (6, 4)
    with pytest.raises(ValueError, match="closed"):
        mesh_edges(tetra[:3])
    with pytest.raises(ValueError, match="closed"):
        mesh_edges(np.array([[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 3, 2]]))  # one face flipped
