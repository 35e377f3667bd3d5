"""Tests of the pyrender backend (mocap_gym.rendering.pyrender_backend) and its GL setup (gl.py).

They need a headless OpenGL platform (EGL or OSMesa, see docs/rendering.md). Without one the
module is skipped with the reason, unless ``MOCAP_GYM_REQUIRE_GL=1`` (set by ``.ci/run``), which
turns the missing platform into a failure: CI must not pass by skipping the reference renderer.

Independent references used here: the camera model's own point projection
(:meth:`CameraRig.project`), and an exact numpy rasteriser of the tracking model for pinhole
cameras (a rigid convex part projects to the convex hull of its projected hull vertices; a pixel
is covered iff its centre is inside).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from mocap_gym.body.mesh import load_body
from mocap_gym.cameras import CameraRig, default_rig
from mocap_gym.rendering import gl

V_DEFAULT = 4


def _require_gl() -> None:
    try:
        gl.import_pyrender()
        probe = object()
        gl.shared_offscreen(probe, 8, 8)
        gl.release_offscreen(probe)
    except gl.GLUnavailableError as exc:
        if os.environ.get("MOCAP_GYM_REQUIRE_GL") == "1":
            pytest.fail(f"MOCAP_GYM_REQUIRE_GL=1 but no OpenGL platform works: {exc}")
        pytest.skip(f"no headless OpenGL platform: {exc}", allow_module_level=True)


_require_gl()

from mocap_gym.rendering.fidelity import fidelity_poses  # noqa: E402
from mocap_gym.rendering.pyrender_backend import PyrenderRenderer  # noqa: E402

# ---------------------------------------------------------------- helpers and fixtures


def iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU over the last two axes of two bool arrays; 0 where both are empty (stricter than
    :func:`mocap_gym.rendering.fidelity.iou`: two empty renders must not pass as equal)."""
    inter = (a & b).sum(axis=(-2, -1))
    union = (a | b).sum(axis=(-2, -1))
    return inter / np.maximum(union, 1)


def centroid(mask: np.ndarray) -> np.ndarray:
    """(u, v) centroid of a (H, W) mask, pixels (integer-centre convention)."""
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean(), rows.mean()])


def convex_raster(points_uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """Exact coverage of the convex hull of 2D points (P, 2): pixel centres inside, (H, W) bool."""
    from scipy.spatial import ConvexHull

    hull = points_uv[ConvexHull(points_uv).vertices]  # counter-clockwise in (u, v)
    lo = np.maximum(np.floor(hull.min(0)).astype(int), 0)
    hi = np.minimum(np.ceil(hull.max(0)).astype(int), [width - 1, height - 1])
    out = np.zeros((height, width), dtype=bool)
    if np.any(hi < lo):
        return out
    uu, vv = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
    inside = np.ones(uu.shape, dtype=bool)
    a, b = hull, np.roll(hull, -1, axis=0)
    for (ax, ay), (bx, by) in zip(a, b, strict=True):
        inside &= (bx - ax) * (vv - ay) - (by - ay) * (uu - ax) >= 0
    out[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1] = inside
    return out


def parts_reference(body, rig: CameraRig, pose: np.ndarray) -> np.ndarray:
    """(V, H, W) union of the parts' projected hulls (exact for pinhole cameras)."""
    parts = body.posed_parts(pose[None])
    out = np.zeros((len(rig), rig[0].height, rig[0].width), dtype=bool)
    for v, cam in enumerate(rig):
        for pts in parts:
            out[v] |= convex_raster(cam.project(pts[0]), cam.width, cam.height)
    return out


def pinhole(rig: CameraRig, alpha_c: float = 0.0) -> CameraRig:
    return CameraRig(tuple(c.replace(kc=np.zeros(5), alpha_c=alpha_c) for c in rig))


@pytest.fixture(scope="module")
def body():
    return load_body("model")


@pytest.fixture(scope="module")
def rig():
    return default_rig()


@pytest.fixture(scope="module")
def poses(body):
    return fidelity_poses(body, 12, seed=2)


@pytest.fixture(scope="module")
def parts_renderer(rig, body):
    r = PyrenderRenderer(rig, body, "parts")
    yield r
    r.close()


@pytest.fixture(scope="module")
def skinned_renderer(rig, body):
    r = PyrenderRenderer(rig, body, "skinned")
    yield r
    r.close()


@pytest.fixture(scope="module")
def parts_masks(parts_renderer, poses):
    return parts_renderer.render(poses)


@pytest.fixture(scope="module")
def skinned_masks(skinned_renderer, poses):
    return skinned_renderer.render(poses)


# ---------------------------------------------------------------- GL setup


def test_gl_platform_and_patches():
    pyrender = gl.import_pyrender()
    assert gl.gl_platform() in gl.PLATFORMS
    assert os.environ["PYOPENGL_PLATFORM"] == gl.gl_platform()
    assert np.infty == np.inf  # restored for pyrender under numpy 2  # noqa: NPY201
    assert pyrender.shader_program.ShaderProgramCache.get_program._mocap_gym_patched


def test_context_key_uses_the_raw_pointer_value():
    import ctypes

    # Two distinct pointer objects to one address (what PyOpenGL >= 3.1.4 returns on OSMesa).
    buf = ctypes.create_string_buffer(8)
    p1, p2 = ctypes.cast(buf, ctypes.c_void_p), ctypes.cast(buf, ctypes.POINTER(ctypes.c_char))
    assert p1 is not p2
    assert gl._context_key(p1) == gl._context_key(p2) == ctypes.addressof(buf)
    assert gl._context_key(12345) == 12345


def test_shader_cache_hits_across_renders(parts_renderer, body):
    cache = parts_renderer._gl._renderer._program_cache._program_cache
    parts_renderer.render(body.rest_pose())
    parts_renderer.render_color(body.rest_pose())
    n = len(cache)
    parts_renderer.render(body.rest_pose())
    parts_renderer.render_color(body.rest_pose())
    assert len(cache) == n, "pyrender recompiled shaders: the program-cache fix is not working"


# ---------------------------------------------------------------- masks


@pytest.mark.parametrize("geometry", ["skinned", "parts"])
def test_rest_pose_masks_binary_and_nonempty(geometry, rig, body, parts_renderer, skinned_renderer):
    r = parts_renderer if geometry == "parts" else skinned_renderer
    m = r.render(body.rest_pose())
    assert m.shape == (1, V_DEFAULT, 480, 640)
    assert m.dtype == np.bool_
    area = m.sum(axis=(2, 3))[0]
    assert np.all(area > 2000), area  # a 1.8 m subject spans about half the image height
    # Wholly inside every image: nothing on the border.
    assert not m[..., 0, :].any() and not m[..., -1, :].any()
    assert not m[..., :, 0].any() and not m[..., :, -1].any()


@pytest.mark.parametrize("alpha_c", [0.0, 0.02])
def test_pinhole_masks_match_exact_hull_raster(body, poses, alpha_c):
    """No distortion: pyrender's parts silhouette = the exact union of projected hulls.

    Catches the +0.5 pixel-centre offset (IoU 0.96 without), a y flip, and a missing skew term.
    """
    rig = pinhole(default_rig(), alpha_c)
    with PyrenderRenderer(rig, body, "parts") as r:
        got = r.render(poses[:3])
    for n in range(3):
        ref = parts_reference(body, rig, poses[n])
        scores = iou(got[n], ref)
        assert scores.min() > 0.998, scores
        for v in range(len(rig)):
            assert np.abs(centroid(got[n, v]) - centroid(ref[v])).max() < 0.05


@pytest.mark.parametrize("geometry", ["skinned", "parts"])
def test_projected_joints_land_inside_silhouettes(
    geometry, rig, body, poses, parts_masks, skinned_masks
):
    masks = parts_masks if geometry == "parts" else skinned_masks
    _, joints = body.forward(poses)  # (N, 16, 3) mm
    uv = rig.project(joints)  # (N, V, 16, 2), with the lens distortion
    ij = np.rint(uv).astype(int)
    n, v, _ = np.meshgrid(*map(np.arange, ij.shape[:3]), indexing="ij")
    inside = masks[n, v, ij[..., 1], ij[..., 0]]
    assert inside.mean() > 0.99, f"{(~inside).sum()} of {inside.size} joint projections outside"


def triangles_raster(uv: np.ndarray, faces: np.ndarray, width: int, height: int) -> np.ndarray:
    """Exact coverage of projected triangles (P, 2) px, (F, 3): pixel centres inside, (H, W)."""
    tri = uv[faces]  # (F, 3, 2)
    lo = np.floor(tri.min(1)).astype(int)
    k = int((np.ceil(tri.max(1)).astype(int) - lo).max()) + 1
    du, dv = np.meshgrid(np.arange(k), np.arange(k))
    pu = lo[:, 0, None, None] + du  # (F, k, k) candidate pixel centres
    pv = lo[:, 1, None, None] + dv
    a, b, c = tri[:, 0, None, None], tri[:, 1, None, None], tri[:, 2, None, None]

    def side(p, q):  # (F, k, k) cross product of (q - p) and (pixel - p)
        return (q[..., 0] - p[..., 0]) * (pv - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            pu - p[..., 0]
        )

    s1, s2, s3 = side(a, b), side(b, c), side(c, a)
    inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
    inside &= (pu >= 0) & (pu < width) & (pv >= 0) & (pv < height)
    out = np.zeros((height, width), dtype=bool)
    out[pv[inside], pu[inside]] = True
    return out


def test_silhouette_centroid_near_projected_body_centroid(rig, body, poses, skinned_masks):
    """The skinned silhouette vs its projected triangles (the camera model, distortion included).

    Pre-distorted vertices with straight edges between them are exactly these triangles (their
    sagitta through the lens is below 0.002 px): what remains is rasteriser precision and the
    tie rule on pixel centres that fall on an edge (measured IoU >= 0.9994, centroids 0.025 px).
    """
    faces = np.asarray(body.faces)
    for n in (0, 1):
        uv = rig.project(body.skin(poses[n : n + 1])[0])  # (V, P, 2)
        for v, cam in enumerate(rig):
            ref = triangles_raster(uv[v], faces, cam.width, cam.height)
            got = skinned_masks[n, v]
            assert iou(got, ref) > 0.998, (n, v)
            assert np.abs(centroid(got) - centroid(ref)).max() < 0.1, (n, v)


def test_skinned_triangles_are_small_on_the_default_rig(rig, body, poses):
    """Why the skinned mesh needs no subdivision: its edges are short, their sagitta tiny."""
    f = np.asarray(body.faces)
    e = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), 1), axis=0)
    verts = body.skin(poses[:4])
    uv = rig.project(verts)  # (N, V, P, 2)
    a, b = uv[:, :, e[:, 0]], uv[:, :, e[:, 1]]
    mid = rig.project(0.5 * (verts[:, e[:, 0]] + verts[:, e[:, 1]]))
    length = np.linalg.norm(b - a, axis=-1)
    d = (b - a) / np.maximum(length[..., None], 1e-9)
    sagitta = np.abs(d[..., 0] * (mid - a)[..., 1] - d[..., 1] * (mid - a)[..., 0])
    assert np.median(length) < 1.5 and length.max() < 15, (np.median(length), length.max())
    assert sagitta.max() < 0.005, sagitta.max()


def test_mask_bounding_box_matches_projected_vertices(rig, body, poses, skinned_masks):
    uv = rig.project(body.skin(poses))  # (N, V, P, 2), with distortion
    for n in range(len(poses)):
        for v in range(len(rig)):
            rows, cols = np.nonzero(skinned_masks[n, v])
            lo, hi = uv[n, v].min(0), uv[n, v].max(0)
            assert abs(cols.min() - lo[0]) < 1.5 and abs(cols.max() - hi[0]) < 1.5
            assert abs(rows.min() - lo[1]) < 1.5 and abs(rows.max() - hi[1]) < 1.5


def distorted_parts_reference(body, rig: CameraRig, pose: np.ndarray) -> np.ndarray:
    """(V, H, W) exact tracking-model silhouettes through distorted cameras.

    A pixel is covered iff its ray (its centre undistorted by the camera model's own inverse)
    falls inside a part's pinhole-projected convex hull: no rasteriser and no warp involved.
    """
    from scipy.spatial import ConvexHull

    parts = body.posed_parts(pose[None])
    out = np.zeros((len(rig), rig[0].height, rig[0].width), dtype=bool)
    for v, cam in enumerate(rig):
        flat = cam.replace(kc=np.zeros(5))
        jj, ii = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
        xy = cam.normalized_from_pixels(np.stack([jj, ii], -1).astype(float), iterations=50)
        pu = cam.fc[0] * (xy[..., 0] + cam.alpha_c * xy[..., 1]) + cam.cc[0]
        pv = cam.fc[1] * xy[..., 1] + cam.cc[1]
        for pts in parts:
            q = flat.project(pts[0])
            hull = q[ConvexHull(q).vertices]
            box = cam.project(pts[0])  # distorted extent, plus a margin for the bent edges
            lo = np.maximum(np.floor(box.min(0)).astype(int) - 4, 0)
            hi = np.minimum(np.ceil(box.max(0)).astype(int) + 5, [cam.width, cam.height])
            u, w = pu[lo[1] : hi[1], lo[0] : hi[0]], pv[lo[1] : hi[1], lo[0] : hi[0]]
            inside = np.ones(u.shape, dtype=bool)
            for (ax, ay), (bx, by) in zip(hull, np.roll(hull, -1, axis=0), strict=True):
                inside &= (bx - ax) * (w - ay) - (by - ay) * (u - ax) >= 0
            out[v, lo[1] : hi[1], lo[0] : hi[0]] |= inside
    return out


@pytest.fixture(scope="module")
def strong_case(body):
    """Strong barrel distortion, body off the optical axes: rigs, pose, exact reference."""
    base = pinhole(default_rig())
    strong = CameraRig(tuple(c.replace(kc=[-0.35, 0.12, 0.001, -0.001, 0.0]) for c in base))
    pose = body.rest_pose().copy()
    pose[:2] = (900.0, -700.0)  # off the optical axes, where distortion is large
    return base, strong, pose, distorted_parts_reference(body, strong, pose)


def test_distortion_follows_point_projection(body, strong_case):
    """Pre-distorted geometry is exact at supersample=1 (measured IoU >= 0.9999, 0.013 px)."""
    base, strong, pose, ref = strong_case
    with PyrenderRenderer(base, body, "parts") as r:
        straight = r.render(pose)[0]
    with PyrenderRenderer(strong, body, "parts") as r:
        got = r.render(pose)[0]
    moved = [np.abs(centroid(a) - centroid(b)).max() for a, b in zip(got, straight, strict=True)]
    assert max(moved) > 5.0, moved  # the test is sensitive: distortion moves the body pixels
    assert iou(straight, ref).mean() < 0.85
    scores = iou(got, ref)
    assert scores.min() > 0.998, scores
    for v in range(len(strong)):
        assert np.abs(centroid(got[v]) - centroid(ref[v])).max() < 0.05
    _, joints = body.forward(pose[None])
    ij = np.rint(strong.project(joints[0])).astype(int)  # (V, 16, 2)
    vv = np.arange(len(strong))[:, None]
    assert got[vv, ij[..., 1], ij[..., 0]].mean() > 0.99


def test_default_rig_masks_match_exact_reference(body, rig, poses, parts_masks):
    """Default rig (mild barrel distortion), supersample=1: measured IoU >= 0.9997."""
    for n in range(3):
        scores = iou(parts_masks[n], distorted_parts_reference(body, rig, poses[n]))
        assert scores.min() > 0.998, (n, scores)


def test_distortion_warp_is_the_coarser_method(body, strong_case):
    """distortion="warp" (kept for comparison): nearest-pixel warp, up to 0.5/s px off."""
    _, strong, pose, ref = strong_case
    with PyrenderRenderer(strong, body, "parts", distortion="warp") as r:
        warped = r.render(pose)[0]
    with PyrenderRenderer(strong, body, "parts", distortion="warp", supersample=3) as r:
        fine = r.render(pose)[0]
    s1, s3 = iou(warped, ref), iou(fine, ref)
    assert s1.min() > 0.965 and s1.mean() > 0.97, s1  # measured 0.971-0.982
    assert s3.min() > 0.99 and s3.mean() > s1.mean(), (s1, s3)
    for v in range(len(strong)):
        assert np.abs(centroid(warped[v]) - centroid(ref[v])).max() < 0.5
        assert np.abs(centroid(fine[v]) - centroid(ref[v])).max() < 0.2


def test_hulls_are_refined_for_a_close_subject(body):
    """A subject ~1.9 m from a camera: finer hull levels are chosen per pose, still exact."""
    rig = CameraRig(tuple(c.replace(kc=[-0.35, 0.12, 0.001, -0.001, 0.0]) for c in default_rig()))
    pose = body.rest_pose().copy()
    pose[:2] = rig[0].center[:2] / np.linalg.norm(rig[0].center[:2]) * 2600.0
    with PyrenderRenderer(rig, body, "parts") as r:
        got = r.render(pose)[0]
        levels = [len(h) - 1 for h in r._hulls]
    assert max(levels) >= 2, levels  # level 1 is what the rig's distance asks for
    scores = iou(got, distorted_parts_reference(body, rig, pose))
    assert scores.min() > 0.998, scores


def test_subdivision_is_conforming_and_bounded(body):
    from mocap_gym.rendering._hull_subdivision import subdivide

    pm = body.parts_model
    for j in (0, 10):
        p, f = subdivide(pm.points[j], pm.faces[j], 20.0)
        e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        assert np.linalg.norm(p[e[:, 0]] - p[e[:, 1]], axis=1).max() <= 20.0
        # closed and consistently wound: every directed edge once, its reverse once
        assert len({tuple(x) for x in e}) == len(e)
        assert {tuple(x) for x in e} == {tuple(x) for x in e[:, ::-1]}

        # the same surface: same area, every new point on the hull
        def area(pts, faces):
            t = pts[faces]
            return np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()

        assert area(p, f) == pytest.approx(area(np.asarray(pm.points[j]), pm.faces[j]), rel=1e-9)


def test_supersampling_keeps_exact_masks(rig, body, parts_masks, poses):
    """Masks are centre samples at any scale: supersample=3 changes them only at ties."""
    with PyrenderRenderer(rig, body, "parts", supersample=3) as r:
        fine = r.render(poses[:2])
        rgb, depth = r.render_color(poses[:2])
    assert iou(fine, parts_masks[:2]).min() > 0.999  # measured >= 0.9997
    assert rgb.shape == (2, V_DEFAULT, 480, 640, 3) and ((depth > 0) == fine).mean() > 0.999


# ---------------------------------------------------------------- colour and depth


@pytest.mark.parametrize("geometry", ["skinned", "parts"])
def test_render_color(geometry, rig, body, poses, parts_renderer, skinned_renderer):
    r = parts_renderer if geometry == "parts" else skinned_renderer
    rgb, depth = r.render_color(poses[:2])
    masks = r.render(poses[:2])
    assert rgb.shape == (2, V_DEFAULT, 480, 640, 3) and rgb.dtype == np.uint8
    assert depth.shape == (2, V_DEFAULT, 480, 640) and depth.dtype == np.float32
    fg = depth > 0
    assert (fg == masks).mean() > 0.998  # multisampled edges differ from SEG by a few pixels
    assert rgb[fg].mean() > 40
    import cv2

    near = np.stack(
        [
            cv2.dilate(m.astype(np.uint8), np.ones((3, 3), np.uint8))
            for m in masks.reshape(-1, 480, 640)
        ]
    )
    stray = rgb.reshape(-1, 480, 640, 3)[near == 0].any(axis=-1)
    # black away from the body, but for sub-pixel details (fingers) only multisampling catches
    assert stray.sum() < 1e-3 * fg.sum(), stray.sum()
    # depth is the camera-frame z (mm) of the body: compare with the projected joints' depths
    _, joints = body.forward(poses[:2])
    _, z = rig.project_with_depth(joints)  # (2, V, 16)
    for n in range(2):
        for v in range(V_DEFAULT):
            d = depth[n, v][fg[n, v]]
            assert z[n, v].min() - 400 < d.min() and d.max() < z[n, v].max() + 400


# ---------------------------------------------------------------- the two backends


def test_fast_backend_matches_pyrender(rig, body, poses, parts_masks, record_property):
    """THE KEY TEST: silhouette IoU fast vs pyrender, tracking model, distorted default rig.

    Measured: mean 0.9992, per camera >= 0.9991, min 0.9984 (pyrender vs the exact per-ray
    reference 0.9999: what remains is the fast backend's own approximation).
    """
    try:
        from mocap_gym.rendering.fast import FastRenderer
    except ImportError as exc:
        pytest.skip(f"mocap_gym.rendering.fast is not importable: {exc}")
    fast = FastRenderer(rig, body, "parts").render(poses)
    scores = iou(fast, parts_masks)  # (N, V)
    print(
        f"\nIoU fast vs pyrender (parts), per camera: {scores.mean(0).round(4)}, mean {scores.mean():.4f}"
    )
    record_property("iou_fast_vs_pyrender", float(scores.mean()))
    assert scores.mean() >= 0.997
    assert np.all(scores.mean(axis=0) >= 0.995), scores.mean(axis=0)
    assert scores.min() > 0.99


def test_fast_skinned_geometry_fidelity(rig, body, poses, skinned_masks, record_property):
    """The fast backend's "skinned" geometry (decimated mesh) vs pyrender's full skinned mesh.

    Over the rest pose and 11 poses with ±0.5 rad on the 39-DOF rotations, every camera of the
    default rig: mean IoU >= 0.97 and minimum >= 0.95 (measured 0.982 / 0.976).
    """
    from mocap_gym.rendering.fast import FastRenderer

    scores = iou(FastRenderer(rig, body, "skinned").render(poses), skinned_masks)
    print(
        f"\nIoU fast skinned vs pyrender skinned: mean {scores.mean():.4f} (per camera "
        f"{np.round(scores.mean(axis=0), 4).tolist()}), min {scores.min():.4f}, "
        f"rest pose {scores[0].mean():.4f}"
    )
    record_property("iou_fast_skinned_vs_skinned", float(scores.mean()))
    assert scores.shape == (12, V_DEFAULT)
    assert scores.mean() >= 0.97
    assert scores.min() >= 0.95


def test_tracking_model_fidelity(parts_masks, skinned_masks, record_property):
    """Reported, loosely bounded: IoU of the rigid tracking model vs the skinned mesh."""
    scores = iou(parts_masks, skinned_masks)
    print(
        f"\nIoU parts vs skinned (tracking-model fidelity): mean {scores.mean():.4f}, "
        f"min {scores.min():.4f}, rest pose {scores[0].mean():.4f}"
    )
    record_property("iou_parts_vs_skinned", float(scores.mean()))
    assert scores.mean() > 0.8


# ---------------------------------------------------------------- bad input and lifecycle


@pytest.mark.parametrize(
    "bad", [np.zeros((2, 50)), np.zeros((2, 3, 51)), np.full((1, 51), np.nan)], ids=str
)
def test_bad_poses_raise(parts_renderer, bad):
    with pytest.raises(ValueError, match="pose"):
        parts_renderer.render(bad)
    with pytest.raises(ValueError, match="pose"):
        parts_renderer.render_color(bad)


def test_bad_arguments_raise(rig, body):
    with pytest.raises(ValueError, match="geometry"):
        PyrenderRenderer(rig, body, "capsules")
    with pytest.raises(ValueError, match="supersample"):
        PyrenderRenderer(rig, body, "parts", supersample=2)
    with pytest.raises(ValueError, match="distortion"):
        PyrenderRenderer(rig, body, "parts", distortion="remap")
    with pytest.raises(ValueError, match="max_edge_px"):
        PyrenderRenderer(rig, body, "parts", max_edge_px=0)
    with pytest.raises(ValueError, match="znear"):
        PyrenderRenderer(rig, body, "parts", znear=0.0)
    folded = CameraRig(tuple(c.replace(kc=[-1.5, 0, 0, 0, 0]) for c in rig))
    with pytest.raises(ValueError, match="distortion"):
        PyrenderRenderer(folded, body, "parts")


def test_renderers_share_one_context_and_close(rig, body, parts_renderer):
    with PyrenderRenderer(rig, body, "skinned") as other:
        assert other._gl is parts_renderer._gl  # one GL context per process
        other.render(body.rest_pose())
    assert parts_renderer.render(body.rest_pose()).any()  # still usable after the other closed
    with pytest.raises(ValueError, match="closed"):
        other.render(body.rest_pose())
    other.close()  # idempotent


def test_gl_camera_look_along():
    """The GL camera helpers live in rendering.gl_camera: a light's pose looks along -z."""
    from mocap_gym.rendering import gl_camera

    pose = gl_camera.look_along(np.array([0.0, 0.0, -1.0]))
    np.testing.assert_allclose(pose[:3, 2], [0.0, 0.0, 1.0])  # lights shine along their -z
    np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-12)
