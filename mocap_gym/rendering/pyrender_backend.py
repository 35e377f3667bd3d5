"""The pyrender backend: exact OpenGL silhouettes, the correctness reference and the recorder.

:class:`PyrenderRenderer` draws either geometry of a :class:`~mocap_gym.body.mesh.BodyModel`:

* ``"skinned"`` (default): the linear-blend-skinned MakeHuman mesh, what recordings show;
* ``"parts"``: the rigid tracking model, each part's 3D convex hull posed by the FK transforms,
  so that this backend is the reference the fast CPU backend is tested against.

Methods: :meth:`PyrenderRenderer.render` gives binary masks ``(N, V, H, W) bool``;
:meth:`PyrenderRenderer.render_color` gives shaded colour images ``(N, V, H, W, 3) uint8`` (a
skin-like material under one directional and an ambient light, on black) with depth
``(N, V, H, W) float32`` mm (camera-frame ``z``; 0 = background), for compositing a subject over
a background scene. Use ``depth > 0`` as the compositing mask.

How a calibrated camera becomes an OpenGL camera (see :mod:`mocap_gym.cameras.camera` for the
model and docs/rendering.md for measurements):

* **Masks are exact.** Masks are rendered with ``RenderFlags.SEG``, which disables pyrender's 4x
  multisampling: a pixel is set iff its centre is covered (GL's rasterisation rule). Colour
  images are multisampled (smooth edges).
* **Pixel centres.** Our cameras put pixel centres at integer coordinates (OpenCV, Bouguet);
  pyrender's ``IntrinsicsCamera`` puts them at +0.5, so it receives ``cx + 0.5, cy + 0.5``.
* **Axes.** OpenCV's camera looks along +z with y down; OpenGL's along -z with y up: the camera
  node's pose is ``[Rᵀ·diag(1, -1, -1) | -Rᵀ T]`` (camera to world).
* **Skew.** ``IntrinsicsCamera`` has none; :class:`_SkewIntrinsicsCamera` adds the term
  ``P[0, 1] = -2·fx·alpha_c / width`` to its projection matrix, which makes
  ``u = fx·(x + alpha_c·y) + cx`` exact.
* **Lens distortion.** A rasteriser draws straight edges straight, so distortion cannot be put
  into the projection. Each camera with ``kc ≠ 0`` is rendered as its undistorted pinhole
  (same ``fc``, ``alpha_c``) on a canvas padded to cover every ray of the distorted image, and
  the result is warped with ``cv2.remap``: every output pixel centre is mapped once, at
  construction, through the inverse distortion (Bouguet's fixed-point iteration, checked to
  1e-3 px by re-projecting) to the pinhole image, and takes the nearest pinhole pixel. Geometry is
  exact (curved edges come out curved); the only error is that nearest-neighbour sampling, at
  most half a pinhole pixel at silhouette boundaries. ``supersample=s`` (odd) renders the pinhole
  at s-times the resolution and shrinks that to 0.5/s pixel. Measured on the default rig (mild
  barrel distortion, 640x480, tracking model, 8 poses), mean IoU against ``supersample=7``:
  0.989 at s=1 (95 ms per 4-camera pose on llvmpipe), 0.994 at s=3 (0.5 s), 0.996 at s=5
  (2.3 s). Cameras without distortion are drawn 1:1 at s=1, exactly. Pre-distorting the
  vertices instead would bend nothing between them (wrong for large triangles such as the
  hull faces).

pyrender has no batching: every candidate and camera is one GL draw (~13 ms at 640x480 on
llvmpipe), so the loop over candidates in :meth:`render` is inherent. Use the fast backend for
fitness evaluations; this one is the reference and the recorder.

One GL context per process (two pyrender EGL contexts, or pyrender with moderngl, crash each
other): every :class:`PyrenderRenderer` shares the process's one ``OffscreenRenderer`` through
:func:`mocap_gym.rendering.gl.shared_offscreen`; :meth:`PyrenderRenderer.close` releases it and
the context goes with its last user.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Any, ClassVar

import cv2
import numpy as np

from mocap_gym.body.mesh import BodyModel
from mocap_gym.body.skeleton import N_JOINTS, check_full_poses
from mocap_gym.cameras.camera import Camera, distort_project
from mocap_gym.rendering.base import SilhouetteRenderer
from mocap_gym.rendering.gl import import_pyrender, release_offscreen, render_lock, shared_offscreen

__all__ = ["PyrenderRenderer"]

#: OpenCV camera axes (x right, y down, z forward) → OpenGL camera axes (x right, y up, z back).
_CV_TO_GL = np.diag([1.0, -1.0, -1.0])
#: Skin-like base colour (linear RGBA) of the default material.
SKIN_RGBA = (0.78, 0.57, 0.47, 1.0)
#: Direction the default light travels (world frame, Z up): from above, front-left of the subject.
LIGHT_DIRECTION = (0.35, 0.45, -0.82)
#: Largest re-projection error (px) accepted when inverting a camera's distortion.
MAX_UNDISTORT_ERROR = 1e-3
_SKIN_CHUNK = 64  # poses skinned at once (13k vertices each)


@cache
def _skew_camera_class() -> type:
    """pyrender ``IntrinsicsCamera`` plus Bouguet's skew (defined once pyrender is imported)."""
    pyrender = import_pyrender()

    class _SkewIntrinsicsCamera(pyrender.IntrinsicsCamera):
        """``IntrinsicsCamera`` whose projection also applies ``u += fx * alpha_c * y``."""

        def __init__(self, fx, fy, cx, cy, alpha_c, znear, zfar):
            super().__init__(fx=fx, fy=fy, cx=cx, cy=cy, znear=znear, zfar=zfar)
            self.alpha_c = float(alpha_c)

        def get_projection_matrix(self, width=None, height=None):
            P = super().get_projection_matrix(width, height)
            # y_gl = -y_cv, so fx*alpha_c*y_cv/z enters the x row as -2*fx*alpha_c/width * y_gl.
            P[0][1] = -2.0 * self.fx * self.alpha_c / float(width)
            return P

    return _SkewIntrinsicsCamera


def _look_along(direction: np.ndarray) -> np.ndarray:
    """A (4, 4) pose whose -z axis is ``direction`` (pyrender lights shine along their -z)."""
    d = np.asarray(direction, dtype=np.float64)
    z = -d / np.linalg.norm(d)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = x, y, z
    return pose


@dataclass
class _View:
    """One camera as drawn: a pinhole on the shared canvas, and how to map it to the image."""

    camera: Camera
    node: Any  # pyrender camera node
    # For a pinhole camera drawn 1:1, the image is the canvas's top-left corner (maps None);
    # otherwise cv2.remap maps in fixed point (CV_16SC2 + CV_16UC1), nearest neighbour.
    map1: np.ndarray | None
    map2: np.ndarray | None

    def to_image(self, canvas: np.ndarray) -> np.ndarray:
        """Canvas (Hc, Wc[, C]) → image (H, W[, C]), same dtype."""
        if self.map1 is None:
            return canvas[: self.camera.height, : self.camera.width]
        return cv2.remap(
            canvas, self.map1, self.map2, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT
        )


def _pinhole_coords(cam: Camera) -> tuple[np.ndarray, np.ndarray] | None:
    """Per image pixel centre, where its ray meets the undistorted pinhole image (px).

    Returns ``(u, v)`` (H, W) float64 in the camera's own pinhole pixel frame (same ``fc``,
    ``cc``, ``alpha_c``, no distortion), or ``None`` when the camera has no distortion.
    """
    if not np.any(cam.kc):
        return None
    jj, ii = np.meshgrid(np.arange(cam.width, dtype=np.float64), np.arange(cam.height))
    uv = np.stack([jj, ii], axis=-1)
    xy = cam.normalized_from_pixels(uv, iterations=50)
    x, y = xy[..., 0], xy[..., 1]
    # Check the inversion by projecting forward through the distortion.
    ud, vd = distort_project(x, y, np.ones_like(x), cam.fc, cam.cc, np.asarray(cam.alpha_c), cam.kc)
    err = np.hypot(ud - jj, vd - ii)
    if not np.all(np.isfinite(err)) or err.max() > MAX_UNDISTORT_ERROR:
        bad = ~(err <= MAX_UNDISTORT_ERROR)
        raise ValueError(
            f"camera {cam.name!r}: the lens distortion kc={cam.kc.tolist()} cannot be inverted over "
            f"the image ({int(bad.sum())} of {bad.size} pixels re-project more than "
            f"{MAX_UNDISTORT_ERROR} px off, worst {np.nanmax(err):.3g} px); the model folds over "
            f"inside the image, so the calibration is not a real lens's"
        )
    u = cam.fc[0] * (x + cam.alpha_c * y) + cam.cc[0]
    v = cam.fc[1] * y + cam.cc[1]
    return u, v


class PyrenderRenderer(SilhouetteRenderer):
    """Silhouettes and colour images through pyrender (OpenGL: EGL or OSMesa), exact.

    Arguments
    =============== ===================== ======== ===============================================
    parameter       type                  default  meaning
    =============== ===================== ======== ===============================================
    ``rig``         CameraRig                      cameras (one image size for all)
    ``body``        BodyModel                      the subject (``load_body(...)``)
    ``geometry``    str                   skinned  ``"skinned"`` (LBS mesh) or ``"parts"`` (hulls)
    ``supersample`` int                   1        pinhole canvas scale (1, 3, 5, 7) for
                                                   distorted cameras (see the module docstring)
    ``znear``       float                 50.0     near clipping plane, mm
    ``zfar``        float                 50000.0  far clipping plane, mm
    ``color``       (4,) float            SKIN     base colour (linear RGBA) of the material
    ``light``       float                 3.0      directional light intensity (along
                                                   :data:`LIGHT_DIRECTION`)
    ``ambient``     float                 0.35     ambient light (grey level)
    =============== ===================== ======== ===============================================

    Shapes: ``full_poses`` (N, 51) float64 (mm, radians) → masks (N, V, H, W) bool;
    ``render_color`` → rgb (N, V, H, W, 3) uint8 and depth (N, V, H, W) float32 mm.
    """

    name: ClassVar[str] = "pyrender"
    GEOMETRIES: ClassVar[tuple[str, ...]] = ("parts", "skinned")

    def __init__(
        self,
        rig,
        body: BodyModel,
        geometry: str = "skinned",
        *,
        supersample: int = 1,
        znear: float = 50.0,
        zfar: float = 50_000.0,
        color: tuple[float, float, float, float] = SKIN_RGBA,
        light: float = 3.0,
        ambient: float = 0.35,
    ) -> None:
        super().__init__(rig, body, geometry)
        if isinstance(supersample, bool) or not isinstance(supersample, (int, np.integer)):
            raise ValueError(f"supersample must be a positive integer, got {supersample!r}")
        if supersample not in (1, 3, 5, 7):
            # Odd only: with an even factor every image pixel centre of an undistorted region maps
            # half-way between two canvas samples, and rounding the tie biases edges by 0.5/s px.
            raise ValueError(f"supersample must be 1, 3, 5 or 7 (odd), got {supersample}")
        if not (0 < znear < zfar and math.isfinite(zfar)):
            raise ValueError(f"need 0 < znear < zfar < inf (mm), got znear={znear}, zfar={zfar}")
        self.supersample = int(supersample)
        self._closed = False
        self._gl: Any = None
        pyrender = import_pyrender()
        self._pyrender = pyrender
        _, H, W = self.image_shape  # validates one image size

        # --- the canvas: every camera's undistorted pinhole, padded to cover its image's rays
        s = self.supersample
        coords = [_pinhole_coords(c) for c in rig.cameras]
        pads, need_w, need_h = [], W, H
        for uv in coords:
            if uv is None:
                pads.append((0, 0))
                continue
            u, v = uv
            px = max(0, math.ceil(-0.5 - u.min()) + 1)
            py = max(0, math.ceil(-0.5 - v.min()) + 1)
            pads.append((px, py))
            need_w = max(need_w, math.ceil(u.max() + px + 0.5) + 1)
            need_h = max(need_h, math.ceil(v.max() + py + 0.5) + 1)
        self.canvas_size = (need_w * s, need_h * s)  # (width, height) of what GL draws

        # --- scene: cameras, light, body
        self._scene = pyrender.Scene(bg_color=(0.0, 0.0, 0.0, 0.0), ambient_light=(ambient,) * 3)
        skew_cls = _skew_camera_class()
        self._views: list[_View] = []
        for c, uv, (px, py) in zip(rig.cameras, coords, pads, strict=True):
            cx, cy = c.cc[0] + px, c.cc[1] + py  # pinhole principal point on the canvas
            gl_cam = skew_cls(
                fx=c.fc[0] * s,
                fy=c.fc[1] * s,
                # integer-centre convention → pyrender's half-pixel one, at scale s
                cx=(cx + 0.5) * s,
                cy=(cy + 0.5) * s,
                alpha_c=c.alpha_c,
                znear=znear,
                zfar=zfar,
            )
            pose = np.eye(4)
            pose[:3, :3] = c.R.T @ _CV_TO_GL
            pose[:3, 3] = c.center
            node = self._scene.add(gl_cam, pose=pose, name=f"camera {c.name}")
            if uv is None and s == 1:
                m1 = m2 = None
            else:
                if uv is None:
                    jj, ii = np.meshgrid(np.arange(c.width, dtype=np.float64), np.arange(c.height))
                    uv = (jj, ii)
                mu = (uv[0] + px + 0.5) * s - 0.5
                mv = (uv[1] + py + 0.5) * s - 0.5
                m1, m2 = cv2.convertMaps(
                    mu.astype(np.float32), mv.astype(np.float32), cv2.CV_16SC2, nninterpolation=True
                )
            self._views.append(_View(c, node, m1, m2))
        self._scene.add(
            pyrender.DirectionalLight(color=np.ones(3), intensity=float(light)),
            pose=_look_along(np.array(LIGHT_DIRECTION)),
            name="light",
        )
        self._material = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=tuple(float(x) for x in color),
            metallicFactor=0.0,
            roughnessFactor=0.8,
        )
        self._body_nodes: list[Any] = []
        if geometry == "parts":
            self._build_parts()
        else:
            faces = np.asarray(body.faces, dtype=np.int64)
            self._faces = faces.astype(np.uint32)
            # vertex normal = sum of the adjacent faces' area-weighted normals: one sparse product
            from scipy.sparse import csr_matrix

            nv, nf = len(body.vertices), len(faces)
            self._vertex_faces = csr_matrix(
                (np.ones(3 * nf), (faces.ravel(), np.repeat(np.arange(nf), 3))), shape=(nv, nf)
            )
        self._gl = shared_offscreen(self, *self.canvas_size)

    # ------------------------------------------------------------------ geometry
    def _build_parts(self) -> None:
        """One node per part holding its hull in rest-pose world coordinates (flat normals)."""
        import trimesh

        pm = self.body.parts_model
        for j in range(N_JOINTS):
            tm = trimesh.Trimesh(pm.points[j], pm.faces[j], process=False)
            mesh = self._pyrender.Mesh.from_trimesh(tm, material=self._material, smooth=False)
            self._body_nodes.append(self._scene.add(mesh, name=f"part {j}"))

    def _pose_parts(self, rot: np.ndarray, pos: np.ndarray) -> None:
        """Set the part nodes to one pose's FK: x ↦ R_j x + (p_j - R_j rest_j)."""
        rest = self.body.skeleton.rest_joints
        for j, node in enumerate(self._body_nodes):
            m = np.eye(4)
            m[:3, :3] = rot[j]
            m[:3, 3] = pos[j] - rot[j] @ rest[j]
            self._scene.set_pose(node, m)

    def _set_skinned(self, vertices: np.ndarray, normals: bool) -> None:
        """Replace the body node by a mesh of one pose's vertices (V, 3) mm."""
        pyrender = self._pyrender
        for node in self._body_nodes:
            self._scene.remove_node(node)
        vn = None
        if normals:
            tri = vertices[self._faces]
            fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            vn = self._vertex_faces @ fn
            vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
        prim = pyrender.Primitive(
            positions=vertices.astype(np.float32),
            normals=None if vn is None else vn.astype(np.float32),
            indices=self._faces,
            material=self._material,
        )
        self._body_nodes = [self._scene.add(pyrender.Mesh([prim]), name="skinned body")]

    def _poses(self, full_poses: np.ndarray, normals: bool):
        """Yield once per pose, after the scene holds that pose's geometry."""
        poses = check_full_poses(full_poses)
        for start in range(0, len(poses), _SKIN_CHUNK):  # chunks bound the skinning memory
            chunk = poses[start : start + _SKIN_CHUNK]
            if self.geometry == "parts":
                rot, pos = self.body.forward(chunk)
                for n in range(len(chunk)):
                    self._pose_parts(rot[n], pos[n])
                    yield
            else:
                verts = self.body.skin(chunk)
                for n in range(len(chunk)):
                    self._set_skinned(verts[n], normals)
                    yield

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError("this PyrenderRenderer is closed; create a new one")

    def _offscreen(self) -> Any:
        """The shared OffscreenRenderer at this renderer's canvas size (hold render_lock)."""
        r = self._gl
        r.viewport_width, r.viewport_height = self.canvas_size
        return r

    # ------------------------------------------------------------------ public API
    def render(self, full_poses: np.ndarray) -> np.ndarray:
        """Exact silhouettes (N, V, H, W) bool of full poses (N, 51) (mm, radians)."""
        self._check_open()
        poses = check_full_poses(full_poses)
        V, H, W = self.image_shape
        out = np.zeros((len(poses), V, H, W), dtype=bool)
        flags = self._pyrender.RenderFlags.SEG
        with render_lock:
            r = self._offscreen()
            for n, _ in enumerate(self._poses(poses, normals=False)):
                seg = {node: (255, 255, 255) for node in self._body_nodes}
                for v, view in enumerate(self._views):
                    self._scene.main_camera_node = view.node
                    color, _ = r.render(self._scene, flags=flags, seg_node_map=seg)
                    out[n, v] = view.to_image(np.ascontiguousarray(color[..., 0])) != 0
        return out

    def render_color(self, full_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shaded colour images and depth of full poses (N, 51) (mm, radians).

        Returns ``rgb`` (N, V, H, W, 3) uint8 (sRGB, black background, multisampled edges) and
        ``depth`` (N, V, H, W) float32: camera-frame z in mm, 0 where no body is seen. Both are
        warped through each camera's distortion like the masks; ``depth > 0`` is the body's
        silhouette for compositing.
        """
        self._check_open()
        poses = check_full_poses(full_poses)
        V, H, W = self.image_shape
        rgb = np.zeros((len(poses), V, H, W, 3), dtype=np.uint8)
        depth = np.zeros((len(poses), V, H, W), dtype=np.float32)
        flags = self._pyrender.RenderFlags.NONE
        with render_lock:
            r = self._offscreen()
            for n, _ in enumerate(self._poses(poses, normals=True)):
                for v, view in enumerate(self._views):
                    self._scene.main_camera_node = view.node
                    color, z = r.render(self._scene, flags=flags)
                    rgb[n, v] = view.to_image(np.ascontiguousarray(color[..., :3]))
                    depth[n, v] = view.to_image(np.ascontiguousarray(z, dtype=np.float32))
        return rgb, depth

    def close(self) -> None:
        """Release the shared GL context (deleted with its last user); idempotent."""
        if not self._closed:
            self._closed = True
            if self._gl is not None:
                release_offscreen(self)
                self._gl = None

    def __enter__(self) -> PyrenderRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            if not getattr(self, "_closed", True):
                self.close()
        except Exception:  # nothing to report to at interpreter teardown
            pass

    def __repr__(self) -> str:
        V, H, W = self.image_shape
        return (
            f"PyrenderRenderer(geometry={self.geometry!r}, cameras={V}, {W}x{H}, "
            f"canvas={self.canvas_size[0]}x{self.canvas_size[1]}, supersample={self.supersample})"
        )
