"""The decimated subject mesh of the small suites: a faithful, coarser surface of the same body."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gym.body.mesh import load_body
from mocap_gym.datasets.suite_names import parse_name
from mocap_gym.datasets.suites import _recording_params
from mocap_gym.datasets.synthetic.subject_mesh import decimate_subject


@pytest.mark.parametrize("subject", ["S1", "S3"])
def test_decimated_mesh_is_a_valid_subset_of_the_full_mesh(subject):
    body = load_body(subject)
    index, faces = decimate_subject(subject, 4000)
    assert 3000 <= len(faces) <= 4000
    assert np.all(np.diff(index) > 0) and index[0] >= 0 and index[-1] < len(body.vertices)
    assert faces.min() == 0 and faces.max() == len(index) - 1  # every kept vertex is used
    assert np.all((faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]))
    assert np.all(faces[:, 0] != faces[:, 2])
    # the kept vertices span the whole body: its bounding box within 2 cm per axis
    full, kept = body.vertices, body.vertices[index]
    np.testing.assert_allclose(kept.min(0), full.min(0), atol=20.0)
    np.testing.assert_allclose(kept.max(0), full.max(0), atol=20.0)


def test_decimated_mesh_keeps_the_surface_area():
    body = load_body("S2")
    index, faces = decimate_subject("S2", 8000)

    def area(v, f):
        t = v[f]
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()

    full = area(body.vertices, body.faces)
    assert abs(area(body.vertices[index], faces) / full - 1.0) < 0.03


@pytest.mark.parametrize("bad", [50, 10**6, 2.5, True])
def test_bad_face_count(bad):
    with pytest.raises(ValueError, match="n_faces"):
        decimate_subject("S1", bad)


def test_only_the_small_v2_variant_draws_a_decimated_mesh_and_v1_keys_are_unchanged():
    """Version 1's cache parameters must not name the new field (its keys would change)."""
    for name in (
        "builtin-v1-small/S1_walking",
        "builtin-v1-full/S1_walking",
        "builtin-full/S1_walking",
    ):
        n = parse_name(name)
        assert n.variant.subject_faces is None
        assert "subject_faces" not in _recording_params(n)["variant"]
    n = parse_name("builtin-small/S1_walking")
    assert _recording_params(n)["variant"]["subject_faces"] == n.variant.subject_faces == 8000


@pytest.mark.slow
def test_decimated_silhouettes_match_the_full_mesh():
    from mocap_gym.rendering.gl import GLUnavailableError, import_pyrender

    try:
        import_pyrender()
    except GLUnavailableError as exc:
        pytest.skip(f"no headless GL: {exc}")
    from mocap_gym.cameras.default import default_rig
    from mocap_gym.datasets.suite_motion import sequence_motion
    from mocap_gym.datasets.synthetic.scene import make_scene
    from mocap_gym.rendering.scene_gl import SceneRenderer

    n = parse_name("builtin-small/S3_boxing")
    poses, _ = sequence_motion(n.canonical)
    body = load_body("S3")
    index, faces = decimate_subject("S3", n.variant.subject_faces)
    ious = []
    with SceneRenderer(default_rig(n.variant.width, n.variant.height), make_scene(0)) as r:
        for v in body.skin(poses[[0, 30, 59]]):
            full = r.render_subject(v, body.faces).mask
            dec = r.render_subject(v[index], faces).mask
            seen = full.any(axis=(1, 2))
            ious += list(((full & dec).sum((1, 2)) / (full | dec).sum((1, 2)))[seen])
    print(f"decimated vs full mesh IoU: mean {np.mean(ious):.4f}, min {np.min(ious):.4f}")
    assert len(ious) >= 6 and np.mean(ious) >= 0.99
