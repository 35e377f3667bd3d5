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
* **Skew.** ``IntrinsicsCamera`` has none; the class of
  :func:`~mocap_gym.rendering.gl_camera.skew_camera_class` adds the term
  ``P[0, 1] = -2·fx·alpha_c / width`` to its projection matrix, which makes
  ``u = fx·(x + alpha_c·y) + cx`` exact.
* **Lens distortion** (``distortion="geometry"``, the default). A rasteriser draws straight
  edges straight, so the distortion cannot go into the projection matrix; it goes into the
  geometry instead. Per camera with ``kc ≠ 0`` every vertex is taken to camera coordinates
  ``(x, y, z)``, its normalised coordinates ``(x/z, y/z)`` are distorted by the camera model
  (Bouguet) to ``(xd, yd)``, and the vertex is drawn at ``(xd·z, yd·z, z)`` (mapped back to the
  world frame) through the undistorted pinhole (same ``fc``, ``cc``, ``alpha_c``): the pinhole
  projection of the moved vertex is the distorted projection of the original, and its depth is
  unchanged. Exact at vertices; between them GL draws straight edges where the lens bends them,
  which is off by the edge's sagitta (∝ length²): below 0.002 px for the skinned mesh's triangles
  (median 0.7 px, longest 10 px on the default rig), so it is drawn as is. The tracking model's
  hull faces are long (up to ~80 px), so for distorted cameras every hull is subdivided in its
  rest coordinates (edge midpoints, conforming: no T-junctions) until each edge is shorter than a
  length chosen from the rig (``max_edge_px`` at the cameras' distance to the origin less 1.5 m);
  per pose, a part whose projected edges (those that can reach the image) are still longer than
  ``max_edge_px`` in some camera is drawn at the next finer level (halved length, computed once
  and kept; at most :data:`MAX_LEVEL` levels). Masks are then exact to the rasteriser's own
  precision at ``supersample=1`` (see docs/rendering.md for the numbers). Vertices at or behind
  the near plane (``z <= znear``) are left undistorted: GL clips them there as before, so a
  triangle crossing the near plane is exact only at its vertices in front of it. The polynomial
  lens model folds back on itself far outside the field of view; beyond a radius just outside
  the image (``CameraView.r_lim``, where it is still one-to-one) a vertex is placed along its
  ray's distorted direction, scaled radially (continuous, monotonic, and outside the image), so
  geometry far outside the view cannot fold into it. ``supersample=s`` (odd) draws the canvas at
  s-times the resolution; masks and depth take the sample at each pixel centre (identical to
  s=1), colour is area-averaged (anti-aliasing on top of the 4x multisampling).
* **The image warp** (``distortion="warp"``, the earlier method, kept for comparison): each
  distorted camera is rendered as its undistorted pinhole on a canvas padded to cover every ray
  of the image, and warped with ``cv2.remap`` (nearest): every output pixel centre is mapped
  once, at construction, through the inverse distortion (checked to 1e-3 px by re-projecting).
  The nearest-neighbour sampling shifts boundaries by up to half a canvas pixel, coherently over
  a region (mean IoU 0.989 against ``supersample=7`` on the default rig); ``supersample=s``
  shrinks that to 0.5/s px at s² the cost.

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
from typing import Any, ClassVar

import cv2
import numpy as np

from mocap_gym.body.mesh import BodyModel
from mocap_gym.body.skeleton import N_JOINTS, check_full_poses
from mocap_gym.rendering._camera_view import CameraView, distortion_radius
from mocap_gym.rendering._hull_subdivision import MAX_LEVEL, Hull, subdivide, unique_edges
from mocap_gym.rendering.base import SilhouetteRenderer
from mocap_gym.rendering.gl import (
    SharedContextUser,
    import_pyrender,
    render_lock,
    shared_offscreen,
)
from mocap_gym.rendering.gl_camera import (
    CV_TO_GL,
    look_along,
    pinhole_coords,
    skew_camera_class,
)

__all__ = ["PyrenderRenderer"]

#: Skin-like base colour (linear RGBA) of the default material.
SKIN_RGBA = (0.78, 0.57, 0.47, 1.0)
#: Direction the default light travels (world frame, Z up): from above, front-left of the subject.
LIGHT_DIRECTION = (0.35, 0.45, -0.82)
_SKIN_CHUNK = 64  # poses skinned at once (13k vertices each)
#: How lens distortion is drawn: pre-distorted vertices (exact) or the pinhole image warped.
DISTORTIONS = ("geometry", "warp")
#: Default bound on the projected edge length (px) of the hulls drawn through distorted cameras.
MAX_EDGE_PX = 8.0


class PyrenderRenderer(SharedContextUser, SilhouetteRenderer):
    """Silhouettes and colour images through pyrender (OpenGL: EGL or OSMesa), exact.

    Arguments
    ================ ===================== ======== ==============================================
    parameter        type                  default  meaning
    ================ ===================== ======== ==============================================
    ``rig``          CameraRig                      cameras (one image size for all)
    ``body``         BodyModel                      the subject (``load_body(...)``)
    ``geometry``     str                   skinned  ``"skinned"`` (LBS mesh) or ``"parts"`` (hulls)
    ``supersample``  int                   1        canvas scale (1, 3, 5, 7): colour is
                                                    area-averaged; masks exact at 1 already (see
                                                    the module docstring)
    ``distortion``   str                   geometry ``"geometry"`` (pre-distorted vertices,
                                                    exact) or ``"warp"`` (warped pinhole image)
    ``max_edge_px``  float                 8.0      longest projected hull edge (px) drawn
                                                    straight through a distorted camera
    ``znear``        float                 50.0     near clipping plane, mm
    ``zfar``         float                 50000.0  far clipping plane, mm
    ``color``        (4,) float            SKIN     base colour (linear RGBA) of the material
    ``light``        float                 3.0      directional light intensity (along
                                                    :data:`LIGHT_DIRECTION`)
    ``ambient``      float                 0.35     ambient light (grey level)
    ================ ===================== ======== ==============================================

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
        distortion: str = "geometry",
        max_edge_px: float = MAX_EDGE_PX,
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
            # Odd only: pixel centres are then canvas pixel centres; with an even factor every
            # image pixel centre falls half-way between two canvas samples.
            raise ValueError(f"supersample must be 1, 3, 5 or 7 (odd), got {supersample}")
        if distortion not in DISTORTIONS:
            raise ValueError(f"distortion must be one of {DISTORTIONS}, got {distortion!r}")
        if not (isinstance(max_edge_px, (int, float)) and 0 < max_edge_px < math.inf):
            raise ValueError(f"max_edge_px must be a positive number, got {max_edge_px!r}")
        if not (0 < znear < zfar and math.isfinite(zfar)):
            raise ValueError(f"need 0 < znear < zfar < inf (mm), got znear={znear}, zfar={zfar}")
        self.supersample = int(supersample)
        self.distortion = distortion
        self.max_edge_px = float(max_edge_px)
        self.znear = float(znear)
        self._closed = False
        self._gl: Any = None
        pyrender = import_pyrender()
        self._pyrender = pyrender
        _, H, W = self.image_shape  # validates one image size
        warp = distortion == "warp"

        # --- the canvas: the image at scale s, or (warp) every camera's undistorted pinhole,
        # padded to cover its image's rays. pinhole_coords also rejects folding calibrations.
        s = self.supersample
        coords = [pinhole_coords(c) for c in rig.cameras]
        pads, need_w, need_h = [], W, H
        for uv in coords:
            if uv is None or not warp:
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
        skew_cls = skew_camera_class()
        self._views: list[CameraView] = []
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
            pose[:3, :3] = c.R.T @ CV_TO_GL
            pose[:3, 3] = c.center
            node = self._scene.add(gl_cam, pose=pose, name=f"camera {c.name}")
            if not warp or (uv is None and s == 1):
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
            view = CameraView(c, node, m1, m2, scale=s)
            if not warp and uv is not None:
                view.predistort, view.r_lim = True, distortion_radius(c, uv)
            self._views.append(view)
        self._scene.add(
            pyrender.DirectionalLight(color=np.ones(3), intensity=float(light)),
            pose=look_along(np.array(LIGHT_DIRECTION)),
            name="light",
        )
        self._material = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=tuple(float(x) for x in color),
            metallicFactor=0.0,
            roughnessFactor=0.8,
        )
        self._body_nodes: list[Any] = []
        self._shown: Any = None  # the mesh tuple the body node holds now
        if geometry == "parts":
            pm = body.parts_model
            faces = [np.asarray(f, dtype=np.int64) for f in pm.faces]
            # level 0: the hulls as they are (pinhole cameras); 1..MAX_LEVEL for distorted ones
            self._hulls = [[Hull(np.asarray(p, np.float64), f, unique_edges(f))]
                           for p, f in zip(pm.points, faces, strict=True)]  # fmt: skip
            self._hull_edge_mm = self._first_edge_mm()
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
    def _first_edge_mm(self) -> float:
        """Hull edge bound (mm) of subdivision level 1: ``max_edge_px`` at the nearest depth
        expected (each distorted camera's distance to the world origin less 1.5 m)."""
        cams = [v.camera for v in self._views if v.predistort]
        if not cams:
            return math.inf
        depth = min(max(float(np.linalg.norm(c.center)) - 1500.0, 300.0) for c in cams)
        return self.max_edge_px * depth / max(float(c.fc.max()) for c in cams)

    def _hull(self, j: int, level: int) -> Hull:
        """Part ``j`` at subdivision ``level`` (computed once, from the level above)."""
        levels = self._hulls[j]
        while len(levels) <= level:
            k = len(levels)
            p, f = subdivide(levels[-1].points, levels[-1].faces, self._hull_edge_mm / 2 ** (k - 1))
            levels.append(Hull(p, f, unique_edges(f)))
        return levels[level]

    def _posed_hulls(self, rot: np.ndarray, pos: np.ndarray, levels: list[int]):
        """World points (M, 3), faces (F, 3) and edges (E, 2) of all parts at ``levels``, with
        each part's first edge index (for per-part reductions)."""
        rest = self.body.skeleton.rest_joints
        pts, faces, edges, first, n_pts, n_edges = [], [], [], [], 0, 0
        for j, level in enumerate(levels):
            h = self._hull(j, level)
            pts.append(h.points @ rot[j].T + (pos[j] - rot[j] @ rest[j]))
            faces.append(h.faces + n_pts)
            edges.append(h.edges + n_pts)
            first.append(n_edges)
            n_pts += len(h.points)
            n_edges += len(h.edges)
        return np.concatenate(pts), np.concatenate(faces), np.concatenate(edges), np.array(first)

    def _too_long(self, uv: np.ndarray, edges: np.ndarray, first: np.ndarray, view: CameraView):
        """Per part (bool): has it a projected edge longer than ``max_edge_px`` that can reach
        the image? (Edges with an end at or behind the near plane do not count: nan pixels.)"""
        a = uv[edges[:, 0]]
        d = uv[edges[:, 1]] - a
        with np.errstate(invalid="ignore"):
            idx = np.flatnonzero(np.hypot(d[:, 0], d[:, 1]) > self.max_edge_px)
        a, d = a[idx], d[idx]
        lo, hi = a + np.minimum(d, 0.0), a + np.maximum(d, 0.0)
        c = view.camera
        seen = (hi[:, 0] > -1.0) & (lo[:, 0] < c.width) & (hi[:, 1] > -1.0) & (lo[:, 1] < c.height)
        bad = np.zeros(len(edges), dtype=bool)
        bad[idx[seen]] = True
        return np.logical_or.reduceat(bad, first)

    def _meshes(self, full_poses: np.ndarray, normals: bool):
        """Yield per pose the mesh each view draws: (positions, faces, normals or None), world.

        Views without pre-distortion share one tuple (the body node is then not re-uploaded).
        """
        poses = check_full_poses(full_poses)
        distorted = [v for v in self._views if v.predistort]
        for start in range(0, len(poses), _SKIN_CHUNK):  # chunks bound the skinning memory
            chunk = poses[start : start + _SKIN_CHUNK]
            if self.geometry == "parts":
                rot, pos = self.body.forward(chunk)
                for n in range(len(chunk)):
                    plain = self._flat(*self._posed_hulls(rot[n], pos[n], [0] * N_JOINTS)[:2],
                                       normals)  # fmt: skip
                    fine: dict[int, tuple] = {}
                    if distorted:
                        levels = [1] * N_JOINTS
                        while True:
                            pw, faces, edges, first = self._posed_hulls(rot[n], pos[n], levels)
                            moved = [v.predistorted(pw, self.znear) for v in distorted]
                            too_long = [
                                self._too_long(uv, edges, first, v)
                                for (_, uv), v in zip(moved, distorted, strict=True)
                            ]
                            coarse = np.any(too_long, axis=0) & (np.array(levels) < MAX_LEVEL)
                            if not coarse.any():
                                break
                            levels = [lv + int(c) for lv, c in zip(levels, coarse, strict=True)]
                        for (p, _), v in zip(moved, distorted, strict=True):
                            fine[id(v)] = self._flat(p, faces, normals, world=pw)
                    yield [fine.get(id(v), plain) for v in self._views]
            else:
                verts = self.body.skin(chunk)
                for n in range(len(chunk)):
                    vn = self._vertex_normals(verts[n]) if normals else None
                    plain = (verts[n], self._faces, vn)
                    yield [
                        (v.predistorted(verts[n], self.znear)[0], self._faces, vn)
                        if v.predistort else plain
                        for v in self._views
                    ]  # fmt: skip

    @staticmethod
    def _flat(points, faces, normals: bool, world=None):
        """Hull mesh for drawing: indexed (masks), or unshared vertices with face normals
        (colour, flat shading); normals from the undistorted ``world`` points when given."""
        if not normals:
            return points, faces.astype(np.uint32), None
        src = (points if world is None else world)[faces]
        fn = np.cross(src[:, 1] - src[:, 0], src[:, 2] - src[:, 0])
        fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-12)
        n_tri = len(faces)
        return (
            points[faces].reshape(-1, 3),
            np.arange(3 * n_tri, dtype=np.uint32).reshape(-1, 3),
            np.repeat(fn, 3, axis=0),
        )

    def _vertex_normals(self, vertices: np.ndarray) -> np.ndarray:
        tri = vertices[self._faces]
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        vn = self._vertex_faces @ fn
        vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
        return vn

    def _show(self, mesh: tuple) -> None:
        """Make the body node hold ``mesh`` = (positions, faces, normals or None), world mm."""
        if mesh is self._shown:
            return
        pyrender = self._pyrender
        for node in self._body_nodes:
            self._scene.remove_node(node)
        positions, faces, vn = mesh
        prim = pyrender.Primitive(
            positions=positions.astype(np.float32),
            normals=None if vn is None else vn.astype(np.float32),
            indices=faces,
            material=self._material,
        )
        self._body_nodes = [self._scene.add(pyrender.Mesh([prim]), name="body")]
        self._shown = mesh

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError("this PyrenderRenderer is closed; create a new one")

    def _offscreen(self) -> Any:
        """The shared OffscreenRenderer at this renderer's canvas size (hold render_lock)."""
        r = self._gl
        r.viewport_width, r.viewport_height = self.canvas_size
        return r

    def _draws(self, poses: np.ndarray, normals: bool):
        """Yield ``(n, v, view)`` with the scene set to draw pose ``n`` through camera ``v``
        (body node and main camera; hold render_lock)."""
        for n, meshes in enumerate(self._meshes(poses, normals)):
            for v, view in enumerate(self._views):
                self._show(meshes[v])
                self._scene.main_camera_node = view.node
                yield n, v, view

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
            for n, v, view in self._draws(poses, normals=False):
                seg = {node: (255, 255, 255) for node in self._body_nodes}
                color, _ = r.render(self._scene, flags=flags, seg_node_map=seg)
                out[n, v] = view.to_image(np.ascontiguousarray(color[..., 0])) != 0
        return out

    def render_color(self, full_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shaded colour images and depth of full poses (N, 51) (mm, radians).

        Returns ``rgb`` (N, V, H, W, 3) uint8 (sRGB, black background, multisampled edges) and
        ``depth`` (N, V, H, W) float32: camera-frame z in mm, 0 where no body is seen. Both go
        through each camera's distortion like the masks; ``depth > 0`` is the body's silhouette
        for compositing.
        """
        self._check_open()
        poses = check_full_poses(full_poses)
        V, H, W = self.image_shape
        rgb = np.zeros((len(poses), V, H, W, 3), dtype=np.uint8)
        depth = np.zeros((len(poses), V, H, W), dtype=np.float32)
        flags = self._pyrender.RenderFlags.NONE
        with render_lock:
            r = self._offscreen()
            for n, v, view in self._draws(poses, normals=True):
                color, z = r.render(self._scene, flags=flags)
                rgb[n, v] = view.to_image(np.ascontiguousarray(color[..., :3]), area=True)
                depth[n, v] = view.to_image(np.ascontiguousarray(z, dtype=np.float32))
        return rgb, depth

    def __repr__(self) -> str:
        V, H, W = self.image_shape
        return (
            f"PyrenderRenderer(geometry={self.geometry!r}, cameras={V}, {W}x{H}, "
            f"canvas={self.canvas_size[0]}x{self.canvas_size[1]}, supersample={self.supersample}, "
            f"distortion={self.distortion!r})"
        )
