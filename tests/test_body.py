"""Skeleton, DOF layouts, the MakeHuman body, skinning and markers."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mocap_gym.body.layouts import PAPER_HIERARCHY, get_layout, layout_names
from mocap_gym.body.mesh import SUBJECTS, SubjectShape, load_body
from mocap_gym.body.skeleton import (
    JOINT_INDEX,
    JOINTS,
    MARKERS,
    PARENTS,
    euler_zyx,
    matrix_to_euler_zyx,
)

angles3 = arrays(np.float64, (3,), elements=st.floats(-3.0, 3.0))


@pytest.fixture(scope="module")
def body():
    return load_body("model")


def random_full(body, n, rng, scale=0.5):
    poses = np.repeat(body.rest_pose()[None], n, axis=0)
    poses[:, 3:] += rng.uniform(-scale, scale, size=(n, 48))
    poses[:, :3] += rng.uniform(-300, 300, size=(n, 3))
    return poses


def test_tree_matches_spec():
    assert len(JOINTS) == 16
    assert PARENTS[0] == -1
    assert all(PARENTS[j] < j for j in range(1, 16))  # parents first
    expect = {"LWrist": "LElbow", "LShoulder": "UpperSpine", "Neck": "UpperSpine", "RHip": "Root"}
    for child, parent in expect.items():
        assert JOINTS[PARENTS[JOINT_INDEX[child]]] == parent


@given(angles3)
def test_euler_round_trip(a):
    r = euler_zyx(a)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(euler_zyx(matrix_to_euler_zyx(r)), r, atol=1e-9)


def test_euler_order_is_zyx():
    rx, ry, rz = 0.3, -0.2, 0.7
    ex = euler_zyx([rx, 0, 0])
    ey = euler_zyx([0, ry, 0])
    ez = euler_zyx([0, 0, rz])
    np.testing.assert_allclose(euler_zyx([rx, ry, rz]), ez @ ey @ ex, atol=1e-12)
    # positive rz turns +X towards +Y
    np.testing.assert_allclose(ez @ [1, 0, 0], [np.cos(rz), np.sin(rz), 0], atol=1e-12)


def test_layout_sizes_and_blocks():
    assert layout_names() == ["28", "39", "51"]
    assert {n: get_layout(n).dim for n in layout_names()} == {"28": 28, "39": 39, "51": 51}
    l39 = get_layout("39")
    assert [len(b) for b in l39.blocks()] == [6, 9, 6, 6, 6, 6]
    assert [len(b) for b in get_layout(28).blocks()] == [6, 6, 4, 4, 4, 4]
    assert len(PAPER_HIERARCHY) == 6
    assert ("LElbow", "ry") in l39.dofs and ("LElbow", "rx") not in l39.dofs
    assert ("UpperSpine", "rx") not in get_layout("28").dofs
    np.testing.assert_array_equal(l39.radius[:3], 100.0)
    np.testing.assert_array_equal(l39.radius[3:], 0.5)


def test_layout_round_trip_and_errors():
    rng = np.random.default_rng(0)
    lay = get_layout("28")
    x = rng.normal(size=(5, 28))
    base = rng.normal(size=51)
    full = lay.to_full(x, base=base)
    np.testing.assert_array_equal(lay.from_full(full), x)
    outside = np.setdiff1d(np.arange(51), lay.index)
    np.testing.assert_array_equal(
        full[:, outside], np.broadcast_to(base[outside], (5, len(outside)))
    )
    with pytest.raises(ValueError, match="unknown DOF layout"):
        get_layout("40")
    with pytest.raises(ValueError, match=r"\(N, 28\)"):
        lay.to_full(np.zeros((2, 27)))
    with pytest.raises(ValueError, match="exactly once"):
        lay.blocks((("root", ("Root",)),))


def test_rest_pose_fk_reproduces_rest(body):
    rot, pos = body.forward(body.rest_pose())
    np.testing.assert_allclose(pos[0], body.skeleton.rest_joints, atol=1e-9)
    np.testing.assert_allclose(rot[0], np.broadcast_to(np.eye(3), (16, 3, 3)), atol=1e-12)
    np.testing.assert_allclose(body.skin(body.rest_pose()[None])[0], body.vertices, atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_fk_preserves_bone_lengths_and_is_rigid(seed):
    body = load_body("model")
    rng = np.random.default_rng(seed)
    poses = random_full(body, 3, rng, scale=1.5)
    rot, pos = body.forward(poses)
    rest = body.skeleton.rest_joints
    for j in range(1, 16):
        p = PARENTS[j]
        np.testing.assert_allclose(
            np.linalg.norm(pos[:, j] - pos[:, p], axis=1),
            np.linalg.norm(rest[j] - rest[p]),
            rtol=1e-9,
        )
    np.testing.assert_allclose(
        rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-9
    )
    np.testing.assert_allclose(pos[:, 0], poses[:, :3])


def test_joint_moves_only_its_subtree(body):
    pose = body.rest_pose()
    bent = pose.copy()
    bent[3 + 3 * JOINT_INDEX["LElbow"] + 1] = 1.0  # elbow flexion ry
    _, p0 = body.forward(pose)
    _, p1 = body.forward(bent)
    moved = np.linalg.norm(p1[0] - p0[0], axis=1) > 1e-6
    assert [JOINTS[j] for j in np.flatnonzero(moved)] == ["LWrist"]
    # positive elbow ry flexes: the wrist gets closer to the shoulder
    s, w = JOINT_INDEX["LShoulder"], JOINT_INDEX["LWrist"]
    assert np.linalg.norm(p1[0, w] - p1[0, s]) < np.linalg.norm(p0[0, w] - p0[0, s])


def test_knee_flexion_moves_foot_backwards(body):
    pose = body.rest_pose()
    bent = pose.copy()
    bent[3 + 3 * JOINT_INDEX["LKnee"]] = 1.0
    a = JOINT_INDEX["LAnkle"]
    assert body.forward(bent)[1][0, a, 1] > body.forward(pose)[1][0, a, 1] + 100  # +Y is backwards


def test_skinning_follows_rigid_parts(body):
    rng = np.random.default_rng(1)
    poses = random_full(body, 2, rng)
    skinned = body.skin(poses)
    rot, pos = body.forward(poses)
    # vertices fully owned by one joint move rigidly with it
    rigid = body.weight_value[:, 0] == 1.0
    j = body.parts[rigid]
    v = body.vertices[rigid]
    expect = np.einsum("nvab,vb->nva", rot[:, j], v - body.skeleton.rest_joints[j]) + pos[:, j]
    np.testing.assert_allclose(skinned[:, rigid], expect, atol=1e-6)


def test_markers(body):
    m = body.markers(body.rest_pose())
    assert m.shape == (1, 15, 3) and len(MARKERS) == 15
    z = dict(zip(MARKERS, m[0, :, 2], strict=True))
    assert z["head"] > z["thorax"] > z["pelvis"] > z["l_knee"] > z["l_ankle"] > 0
    assert m[0, MARKERS.index("l_shoulder"), 0] > 0 > m[0, MARKERS.index("r_shoulder"), 0]
    assert 1500 < body.height < 1900


def test_subjects_differ():
    heights = {s: load_body(s).height for s in SUBJECTS}
    assert len({round(h) for h in heights.values()}) == len(heights)
    assert max(heights.values()) - min(heights.values()) > 100
    s1, model = load_body("S1"), load_body("model")
    assert np.abs(s1.skeleton.rest_joints - model.skeleton.rest_joints).max() > 20


def test_parts_model_is_convex_cover(body):
    pm = body.parts_model
    assert len(pm.points) == 16
    # every part's hull contains that part's vertices (hull faces are outward)
    for j in range(16):
        p, f = pm.points[j], pm.faces[j]
        v = body.vertices[body.parts == j]
        n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        d = np.einsum("fa,vfa->vf", n, v[:, None] - p[f[:, 0]][None])
        assert d.max() < 1e-6
    posed = body.posed_parts(body.rest_pose())
    np.testing.assert_allclose(posed[3][0], pm.points[3], atol=1e-9)


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (np.zeros((2, 50)), r"\(N, 51\)"),
        (np.full((1, 51), np.nan), "finite"),
        (np.full(51, np.inf), "finite"),
    ],
)
def test_bad_poses_raise(body, bad, match):
    with pytest.raises(ValueError, match=match):
        body.forward(bad)


def test_bad_subjects_raise():
    with pytest.raises(ValueError, match="unknown subject"):
        load_body("S9")
    with pytest.raises(ValueError, match="unknown shape targets"):
        load_body(SubjectShape("x", {"giant": 1.0}))
    with pytest.raises(ValueError, match="scale"):
        SubjectShape("x", {}, scale=3.0)


def test_body_pickles(body):
    import pickle

    assert pickle.loads(pickle.dumps(body)) is body


@pytest.mark.skipif(
    not os.environ.get("MOCAP_GYM_ANNY_WHEEL"),
    reason="set MOCAP_GYM_ANNY_WHEEL to the anny-0.6.2 wheel to check the shipped asset rebuilds",
)
def test_shipped_asset_rebuilds_from_wheel():
    from mocap_gym.body import build_asset
    from mocap_gym.body.mesh import _asset

    rebuilt = build_asset.build(Path(os.environ["MOCAP_GYM_ANNY_WHEEL"]))
    shipped = _asset()
    for key, value in rebuilt.items():
        np.testing.assert_array_equal(shipped[key], value, err_msg=key)


@pytest.mark.parametrize("subject", ["model", "S3"])
def test_decimated_mesh_is_closed_outward_and_follows_the_subject(subject):
    """The fast "skinned" geometry's mesh: closed, outward, on the subject's full mesh."""
    from scipy.spatial import cKDTree

    from mocap_gym.rendering.fast import mesh_edges

    b = load_body(subject)
    m = b.lod_mesh
    assert m.faces.shape == (2000, 3) and len(m.vertices) == m.faces.max() + 1
    assert mesh_edges(m.faces).shape == (3000, 4)  # closed 2-manifold: E = 3F / 2
    v = m.vertices[m.faces]
    volume = np.einsum("fa,fa->f", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0
    full = b.vertices[b.faces]
    full_volume = np.einsum("fa,fa->f", full[:, 0], np.cross(full[:, 1], full[:, 2])).sum() / 6
    assert volume == pytest.approx(full_volume, rel=0.03)  # positive: wound outward
    dist, _ = cKDTree(b.vertices).query(m.vertices)
    assert dist.max() < 40.0 and np.median(dist) < 15.0  # mm, on the subject's body
    np.testing.assert_allclose(m.vertices.min(0), b.vertices.min(0), atol=8.0)
    np.testing.assert_allclose(m.vertices.max(0), b.vertices.max(0), atol=8.0)
    np.testing.assert_allclose(m.weight_value.sum(1), 1.0, atol=1e-12)
    assert np.all(m.weight_value >= 0)


def test_skin_lod_rest_pose_is_the_rest_mesh(body):
    np.testing.assert_allclose(body.skin_lod(body.rest_pose()[None])[0], body.lod_mesh.vertices)
