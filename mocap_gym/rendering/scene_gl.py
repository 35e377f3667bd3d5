"""The GL renderer of the scenes of synthetic recordings (``datasets.synthetic.scene.Scene``).

:class:`SceneRenderer` draws a scene through a calibrated :class:`~mocap_gym.cameras.CameraRig`
with pyrender, the camera model exactly as :mod:`mocap_gym.rendering.pyrender_backend` does
(pinhole canvas padded to cover the distorted image, warped by ``cv2.remap``):

* :meth:`SceneRenderer.render_background`, once per rig and scene: the empty scene lit with the
  main light's shadow map (clutter casts shadows), the same without the main light (how the floor
  looks in a shadow), depth, and the floor's pixels;
* :meth:`SceneRenderer.render_subject`, per frame: the subject's mesh alone, drawn only inside
  its bounding box on each canvas (a fraction of the cost of a full frame on a CPU rasteriser):
  colour with coverage (multisampled edges) and an exact segmentation with depth;
  :meth:`SubjectRender.composite` pastes it over the background with a per-pixel depth test, so
  clutter in front occludes the subject;
* :meth:`SceneRenderer.shadow`: the subject's cast shadow on the floor (vertices projected along
  the main light onto ``z = 0``, per-part hulls through each camera, a soft edge).

It uses the process's one GL context (:func:`mocap_gym.rendering.gl.shared_offscreen`).

The scene is taken by its attributes (room size, textures, clutter items, lights: see
:class:`~mocap_gym.datasets.synthetic.scene.Scene`); this module imports nothing from
:mod:`mocap_gym.datasets`. It still uses four private helpers of
:mod:`mocap_gym.rendering.pyrender_backend` (the skewed pinhole camera, light poses, pixel
coordinates, the OpenCV-to-GL axes).

Units: mm; world frame Z up (floor at ``z = 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from mocap_gym.rendering.gl import SharedContextUser

__all__ = ["Background", "SceneRenderer", "SubjectRender"]


def _quad(corners: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two triangles of a quad: corners (4, 3) counter-clockwise seen from the front."""
    n = np.cross(corners[1] - corners[0], corners[2] - corners[0])
    n = n / np.linalg.norm(n)
    return corners, np.repeat(n[None], 4, 0), uv


def _room_meshes(pyrender: Any, scene: Any) -> list[tuple[str, Any]]:
    """Floor and four walls as textured pyrender meshes."""
    sx, sy, h = scene.room
    x0, x1, y0, y1 = -sx / 2, sx / 2, -sy / 2, sy / 2
    idx = np.array([0, 1, 2, 0, 2, 3], np.uint32)
    out = []

    def textured(name, corners, uv, image):
        pos, nrm, tc = _quad(np.asarray(corners, np.float64), np.asarray(uv, np.float64))
        tex = pyrender.Texture(
            source=image,
            source_channels="RGB",
            sampler=pyrender.Sampler(magFilter=9729, minFilter=9987),  # linear, mipmapped
        )
        mat = pyrender.MetallicRoughnessMaterial(
            baseColorTexture=tex, metallicFactor=0.0, roughnessFactor=0.9
        )
        prim = pyrender.Primitive(
            positions=pos.astype(np.float32), normals=nrm.astype(np.float32),
            texcoord_0=tc.astype(np.float32), indices=idx.reshape(-1, 3), material=mat,
        )  # fmt: skip
        out.append((name, pyrender.Mesh([prim], name=name)))

    t = scene.floor_tile_mm
    textured(
        "floor",
        [[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]],
        [[x0 / t, y0 / t], [x1 / t, y0 / t], [x1 / t, y1 / t], [x0 / t, y1 / t]],
        scene.floor_texture,
    )
    w = scene.wall_tile_mm
    v_top = 0.0
    v_bot = 1.0  # texture spans the wall height once; the texture's top row is up
    # each wall faces the room's centre (counter-clockwise seen from inside)
    # each wall faces the room's centre: corners bottom-left, bottom-right, top-right, top-left
    # as seen from inside (counter-clockwise, so GL's back-face culling keeps the inner side)
    walls = {
        "wall north": [[x0, y1, 0], [x1, y1, 0], [x1, y1, h], [x0, y1, h]],
        "wall south": [[x1, y0, 0], [x0, y0, 0], [x0, y0, h], [x1, y0, h]],
        "wall east": [[x1, y1, 0], [x1, y0, 0], [x1, y0, h], [x1, y1, h]],
        "wall west": [[x0, y0, 0], [x0, y1, 0], [x0, y1, h], [x0, y0, h]],
    }
    for name, corners in walls.items():
        length = sx if name in ("wall north", "wall south") else sy
        r = length / w
        textured(
            name, corners, [[0, v_bot], [r, v_bot], [r, v_top], [0, v_top]], scene.wall_texture
        )
    return out


def _clutter_mesh(pyrender: Any, item: Any) -> Any:
    """A clutter item as a pyrender mesh: a box (``size``, ``yaw``) or a cylinder (``radius``)."""
    import trimesh

    if hasattr(item, "size"):  # a Box (a Cylinder has radius and height)
        tm = trimesh.creation.box(extents=item.size)
        m = np.eye(4)
        c, s = math.cos(item.yaw), math.sin(item.yaw)
        m[:2, :2] = [[c, -s], [s, c]]
        m[:3, 3] = (item.center[0], item.center[1], item.z0 + item.size[2] / 2)
        tm.apply_transform(m)
        smooth = False
    else:
        tm = trimesh.creation.cylinder(radius=item.radius, height=item.height, sections=32)
        tm.apply_translation((item.center[0], item.center[1], item.z0 + item.height / 2))
        smooth = False
    mat = pyrender.MetallicRoughnessMaterial(
        baseColorFactor=(*item.color, 1.0), metallicFactor=0.0, roughnessFactor=0.7
    )
    return pyrender.Mesh.from_trimesh(tm, material=mat, smooth=smooth)


# ----------------------------------------------------------------------------------- rendering
@dataclass(frozen=True)
class Background:
    """The empty scene rendered once per camera (what the background model learns).

    ``rgb`` (V, H, W, 3) uint8: lit, with the clutter's shadows; ``shadowed`` (V, H, W, 3) uint8:
    the same without the main light (how a pixel looks inside a cast shadow); ``depth`` (V, H, W)
    float32 mm (camera-frame z, 0 = nothing); ``floor`` (V, H, W) bool: pixels where the floor
    is seen (where the subject's shadow can fall).
    """

    rgb: np.ndarray
    shadowed: np.ndarray
    depth: np.ndarray
    floor: np.ndarray


@dataclass(frozen=True)
class SubjectRender:
    """The subject drawn alone in every camera, in image space (distortion applied).

    ``premult`` (V, H, W, 3) float32 grey levels: colour premultiplied by coverage (multisampled
    edges); ``alpha`` (V, H, W) float32 in [0, 1]: coverage; ``mask`` (V, H, W) bool: the exact
    silhouette (pixel centres), as if nothing stood in front of the subject; ``depth`` (V, H, W)
    float32 mm: camera-frame z of the subject at mask pixels, 0 elsewhere.
    """

    premult: np.ndarray
    alpha: np.ndarray
    mask: np.ndarray
    depth: np.ndarray

    def composite(
        self, background: np.ndarray, scene_depth: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Paste the subject over ``background`` (V, H, W, 3) with a depth test.

        ``scene_depth`` (V, H, W) mm is the empty scene's depth (0 = nothing): where the scene is
        nearer than the subject it stays in front. Returns the image (V, H, W, 3) float32 and the
        subject's visible mask (V, H, W) bool (``mask`` minus the occluded pixels).
        """
        inf = np.float32(np.inf)
        # the subject's depth spread by one pixel, so multisampled edge pixels outside the exact
        # mask are depth-tested too
        d = np.where(self.depth > 0, self.depth, inf)
        kernel = np.ones((3, 3), np.uint8)
        d = np.stack([cv2.erode(x, kernel) for x in d])
        occluded = (scene_depth > 0) & (d > scene_depth)
        a = np.where(occluded, np.float32(0), self.alpha)[..., None]
        out = np.where(occluded[..., None], np.float32(0), self.premult) + (1 - a) * background
        return out, self.mask & ~occluded


@dataclass
class _View:
    camera: Any
    node: Any
    map_u: np.ndarray  # (H, W) float32 canvas column of each image pixel (at canvas scale 1)
    map_v: np.ndarray
    nn1: np.ndarray  # nearest-neighbour maps (fixed point) for masks
    nn2: np.ndarray
    gl_camera: Any  # the pyrender camera (its cx, cy move when a crop is rendered)
    cx: float  # principal point on the full canvas, pyrender's half-pixel convention
    cy: float

    def color(self, canvas: np.ndarray) -> np.ndarray:
        return cv2.remap(canvas, self.map_u, self.map_v, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)  # fmt: skip

    def nearest(self, canvas: np.ndarray) -> np.ndarray:
        return cv2.remap(canvas, self.nn1, self.nn2, cv2.INTER_NEAREST,
                         borderMode=cv2.BORDER_CONSTANT)  # fmt: skip


class SceneRenderer(SharedContextUser):
    """Render a :class:`Scene`, with or without the subject, through a camera rig (pyrender).

    ==================  ==========  ========  ================================================
    parameter           type        default   meaning
    ==================  ==========  ========  ================================================
    ``rig``             CameraRig             V cameras of one image size
    ``scene``           Scene                 ``datasets.synthetic.scene.make_scene``
    ``supersample``     int         1         canvas scale (colour is area-averaged back)
    ``shadows``         bool        True      pyrender's directional shadow map (main light)
    ``znear, zfar``     float       50, 4e4   clipping planes, mm
    ==================  ==========  ========  ================================================

    Outputs are images as the calibrated cameras see them: RGB uint8 (V, H, W, 3), depth float32
    mm (camera-frame z, 0 where nothing is hit). Use as a context manager or call :meth:`close`
    (releases the shared GL context when it is its last user).
    """

    def __init__(
        self,
        rig: Any,
        scene: Any,
        *,
        supersample: int = 1,
        shadows: bool = True,
        znear: float = 50.0,
        zfar: float = 40_000.0,
    ) -> None:
        from mocap_gym.rendering.gl import import_pyrender, shared_offscreen
        from mocap_gym.rendering.pyrender_backend import (
            _CV_TO_GL,
            _look_along,
            _pinhole_coords,
            _skew_camera_class,
        )

        if isinstance(supersample, bool) or not isinstance(supersample, (int, np.integer)):
            raise ValueError(f"supersample must be a positive integer, got {supersample!r}")
        if not 1 <= supersample <= 4:
            raise ValueError(f"supersample must be in 1..4, got {supersample}")
        sizes = {(c.height, c.width) for c in rig.cameras}
        if len(sizes) != 1:
            raise ValueError(f"all cameras must share one image size, got {sorted(sizes)}")
        self.height, self.width = sizes.pop()
        self.rig = rig
        self.scene = scene
        self.supersample = s = int(supersample)
        self.shadows = bool(shadows)
        pyrender = import_pyrender()
        self._pyrender = pyrender
        self._closed = True

        coords = []
        for c in rig.cameras:
            uv = _pinhole_coords(c)
            if uv is None:
                jj, ii = np.meshgrid(np.arange(c.width, dtype=np.float64), np.arange(c.height))
                uv = (jj, ii)
            coords.append(uv)
        pads, need_w, need_h = [], self.width, self.height
        for u, v in coords:
            px = max(0, math.ceil(-0.5 - u.min()) + 1)
            py = max(0, math.ceil(-0.5 - v.min()) + 1)
            pads.append((px, py))
            need_w = max(need_w, math.ceil(u.max() + px + 0.5) + 1)
            need_h = max(need_h, math.ceil(v.max() + py + 0.5) + 1)
        self.canvas_size = (need_w * s, need_h * s)
        self._canvas1 = (need_w, need_h)

        self._scene = pyrender.Scene(
            bg_color=(*scene.sky_color, 1.0), ambient_light=(scene.ambient,) * 3
        )
        skew_cls = _skew_camera_class()
        self._views: list[_View] = []
        for c, (u, v), (px, py) in zip(rig.cameras, coords, pads, strict=True):
            cx, cy = c.cc[0] + px, c.cc[1] + py
            gl_cam = skew_cls(
                fx=c.fc[0] * s, fy=c.fc[1] * s, cx=(cx + 0.5) * s, cy=(cy + 0.5) * s,
                alpha_c=c.alpha_c, znear=znear, zfar=zfar,
            )  # fmt: skip
            pose = np.eye(4)
            pose[:3, :3] = c.R.T @ _CV_TO_GL
            pose[:3, 3] = c.center
            node = self._scene.add(gl_cam, pose=pose, name=f"camera {c.name}")
            mu = (u + px).astype(np.float32)  # on the scale-1 canvas
            mv = (v + py).astype(np.float32)
            nn1, nn2 = cv2.convertMaps(mu, mv, cv2.CV_16SC2, nninterpolation=True)
            self._views.append(_View(c, node, mu, mv, nn1, nn2, gl_cam, gl_cam.cx, gl_cam.cy))
        self._main_light = self._scene.add(
            pyrender.DirectionalLight(color=np.ones(3), intensity=scene.light_intensity),
            pose=_look_along(np.array(scene.light_direction)),
            name="main light",
        )
        self._scene.add(
            pyrender.DirectionalLight(color=np.ones(3), intensity=scene.fill_intensity),
            pose=_look_along(np.array(scene.fill_direction)),
            name="fill light",
        )
        self._bg_nodes = [self._scene.add(m, name=n) for n, m in _room_meshes(pyrender, scene)]
        self._floor_node = self._bg_nodes[0]
        self._bg_nodes += [
            self._scene.add(_clutter_mesh(pyrender, item), name=item.name) for item in scene.clutter
        ]
        self._subject_node: Any = None
        self._background: Background | None = None
        self._subject_material = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=(1.0, 1.0, 1.0, 1.0), metallicFactor=0.0, roughnessFactor=0.75
        )
        self._gl = shared_offscreen(self, *self.canvas_size)
        self._closed = False

    # ------------------------------------------------------------------ internals
    def _shrink(self, canvas: np.ndarray) -> np.ndarray:
        if self.supersample == 1:
            return canvas
        return cv2.resize(canvas, self._canvas1, interpolation=cv2.INTER_AREA)

    def _render_views(self, *, seg: dict | None = None, flags: int | None = None):
        """Yield (view, colour canvas (Hc, Wc, 3), depth canvas) per camera (hold render_lock)."""
        r = self._gl
        r.viewport_width, r.viewport_height = self.canvas_size
        if seg is not None:
            flags = self._pyrender.RenderFlags.SEG
        elif flags is None:
            flags = self._pyrender.RenderFlags.NONE
        for view in self._views:
            self._scene.main_camera_node = view.node
            if seg is not None:
                color, depth = r.render(self._scene, flags=flags, seg_node_map=seg)
            else:
                color, depth = r.render(self._scene, flags=flags)
            yield view, color, depth

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError("this SceneRenderer is closed; create a new one")

    def _set_subject(self, vertices: np.ndarray | None, faces: np.ndarray | None,
                     colors: np.ndarray | None) -> None:  # fmt: skip
        pyrender = self._pyrender
        if self._subject_node is not None:
            self._scene.remove_node(self._subject_node)
            self._subject_node = None
        if vertices is None:
            return
        vertices = np.asarray(vertices, dtype=np.float64)
        faces = np.asarray(faces, dtype=np.int64)
        tri = vertices[faces]
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        # area-weighted vertex normals: one sequential sum per coordinate over the corners in
        # (corner, face) order, the order (and hence the rounding) of np.add.at over k = 0, 1, 2
        idx = faces.T.ravel()
        w = np.tile(fn, (3, 1))
        vn = np.stack(
            [np.bincount(idx, w[:, d], minlength=len(vertices)) for d in range(3)], axis=1
        )
        vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
        prim = pyrender.Primitive(
            positions=vertices.astype(np.float32), normals=vn.astype(np.float32),
            color_0=None if colors is None else np.asarray(colors, np.float32),
            indices=faces.astype(np.uint32), material=self._subject_material,
        )  # fmt: skip
        self._subject_node = self._scene.add(pyrender.Mesh([prim]), name="subject")

    # ------------------------------------------------------------------ public API
    def render_background(self) -> Background:
        """The empty scene as every camera sees it (see :class:`Background`).

        Rendered on the first call and kept (the scene is static). Three passes per camera: colour with the main light's shadow map (clutter casts
        shadows), colour with the main light off (the floor as it looks inside a shadow), and a
        segmentation pass of the floor.
        """
        from mocap_gym.rendering.gl import render_lock

        self._check_open()
        if self._background is not None:  # the scene is static: render it once
            return self._background
        V = len(self._views)
        shape = (V, self.height, self.width)
        rgb = np.zeros((*shape, 3), np.uint8)
        shadowed = np.zeros((*shape, 3), np.uint8)
        depth = np.zeros(shape, np.float32)
        floor = np.zeros(shape, bool)
        flags = self._pyrender.RenderFlags
        with render_lock:
            self._set_subject(None, None, None)
            lit = flags.SHADOWS_DIRECTIONAL if self.shadows else flags.NONE
            for v, (view, color, z) in enumerate(self._render_views(flags=lit)):
                rgb[v] = view.color(self._shrink(np.ascontiguousarray(color[..., :3])))
                depth[v] = view.nearest(self._shrink(np.ascontiguousarray(z, np.float32)))
            main = self._main_light.light
            intensity, main.intensity = main.intensity, 0.0
            try:
                for v, (view, color, _) in enumerate(self._render_views(flags=flags.NONE)):
                    shadowed[v] = view.color(self._shrink(np.ascontiguousarray(color[..., :3])))
            finally:
                main.intensity = intensity
            seg = {node: (0, 0, 0) for node in self._bg_nodes}
            seg[self._floor_node] = (255, 255, 255)
            for v, (view, color, _) in enumerate(self._render_views(seg=seg)):
                floor[v] = self._mask(view, color)
        for a in (rgb, shadowed, depth, floor):
            a.setflags(write=False)
        self._background = Background(rgb=rgb, shadowed=shadowed, depth=depth, floor=floor)
        return self._background

    def render_subject(
        self, vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray | None = None
    ) -> SubjectRender:
        """The subject's mesh alone, per camera, ready to composite (see :class:`SubjectRender`).

        vertices (P, 3) mm, faces (F, 3) int, colors (P, 4) float RGBA per vertex (or None:
        white). Each camera draws only the subject's bounding box on its canvas (the principal
        point shifted by the crop): a colour pass (multisampled, alpha = coverage) and a
        segmentation pass (exact pixel centres, with depth for the occlusion test).
        """
        from mocap_gym.rendering.gl import render_lock

        self._check_open()
        V = len(self._views)
        shape = (V, self.height, self.width)
        premult = np.zeros((*shape, 3), np.float32)
        alpha = np.zeros(shape, np.float32)
        mask = np.zeros(shape, bool)
        depth = np.zeros(shape, np.float32)
        pyrender = self._pyrender
        rf = pyrender.RenderFlags
        boxes = self._crop_boxes(np.asarray(vertices, np.float64))
        cw, ch = self.canvas_size
        r = self._gl
        with render_lock:
            bg_color = self._scene.bg_color
            self._scene.bg_color = np.zeros(4)
            for node in self._bg_nodes:
                node.mesh.is_visible = False
            self._set_subject(vertices, faces, colors)
            seg = {self._subject_node: (255, 255, 255)}
            try:
                for v, view in enumerate(self._views):
                    box = boxes[v]
                    if box is None:
                        continue
                    x0, y0, w, h = box
                    r.viewport_width, r.viewport_height = w, h
                    view.gl_camera.cx, view.gl_camera.cy = view.cx - x0, view.cy - y0
                    self._scene.main_camera_node = view.node
                    color, _ = r.render(self._scene, flags=rf.RGBA)
                    segc, z = r.render(self._scene, flags=rf.SEG, seg_node_map=seg)
                    cv_, cs_, cz_ = (np.zeros((ch, cw, 4), np.float32), np.zeros((ch, cw), np.uint8),
                                     np.zeros((ch, cw), np.float32))  # fmt: skip
                    hh, ww = min(h, ch - y0), min(w, cw - x0)
                    cv_[y0 : y0 + hh, x0 : x0 + ww] = color[:hh, :ww] / np.float32(255)
                    cs_[y0 : y0 + hh, x0 : x0 + ww] = segc[:hh, :ww, 0]
                    cz_[y0 : y0 + hh, x0 : x0 + ww] = z[:hh, :ww]
                    rgba = view.color(self._shrink(cv_))
                    premult[v] = rgba[..., :3] * 255.0
                    alpha[v] = rgba[..., 3]
                    mask[v] = self._mask(view, cs_)
                    depth[v] = view.nearest(self._shrink(cz_))
            finally:
                for view in self._views:
                    view.gl_camera.cx, view.gl_camera.cy = view.cx, view.cy
                self._set_subject(None, None, None)
                for node in self._bg_nodes:
                    node.mesh.is_visible = True
                self._scene.bg_color = bg_color
        return SubjectRender(premult=premult, alpha=alpha, mask=mask, depth=depth)

    def _crop_boxes(self, vertices: np.ndarray) -> list[tuple[int, int, int, int] | None]:
        """Per camera the canvas box (x0, y0, w, h) that holds the subject, or None if unseen."""
        s = self.supersample
        cw, ch = self.canvas_size
        out: list[tuple[int, int, int, int] | None] = []
        for view in self._views:
            c = view.camera
            xc = vertices @ c.R.T + c.T
            z = xc[:, 2]
            if not np.any(z > 1.0):
                out.append(None)
                continue
            if np.any(z <= 1.0):  # partly behind the camera: draw everything
                out.append((0, 0, cw, ch))
                continue
            x, y = xc[:, 0] / z, xc[:, 1] / z
            # pyrender's pixel edges: u_edge = fx * (x + alpha y) + cx (cx in its convention)
            u = view.gl_camera.fx * (x + c.alpha_c * y) + view.cx
            v = view.gl_camera.fy * y + view.cy
            m = 4 * s  # margin, px
            x0 = int(np.clip(np.floor(u.min()) - m, 0, cw))
            x1 = int(np.clip(np.ceil(u.max()) + m, 0, cw))
            y0 = int(np.clip(np.floor(v.min()) - m, 0, ch))
            y1 = int(np.clip(np.ceil(v.max()) + m, 0, ch))
            if x1 <= x0 or y1 <= y0:
                out.append(None)
                continue
            # round sizes up to 32 px so the framebuffer is rarely reallocated
            w = min(cw, -(-(x1 - x0) // 32) * 32)
            h = min(ch, -(-(y1 - y0) // 32) * 32)
            out.append((min(x0, cw - w), min(y0, ch - h), w, h))
        return out

    def shadow(
        self, vertices: np.ndarray, parts: np.ndarray, *, blur_px: float = 1.0
    ) -> np.ndarray:
        """The subject's cast shadow on the floor: (V, H, W) float32 in [0, 1] per camera.

        Every vertex (P, 3) mm is projected onto the floor ``z = 0`` along the main light's
        direction; per body part (``parts`` (P,) part labels) the shadow points are projected
        through each camera (with its distortion) and their 2D convex hull is filled at
        sub-pixel precision (a part's shadow is close to convex); the union is softened by a
        Gaussian of ``blur_px`` pixels (a penumbra). Multiply it with the floor mask of
        :class:`Background` before use: shadows fall on the floor only.
        """
        d = np.asarray(self.scene.light_direction, np.float64)
        d = d / np.linalg.norm(d)
        p = np.asarray(vertices, np.float64)
        flat = p - (p[:, 2:3] / d[2]) * d[None]
        flat[:, 2] = 0.0
        uv, z = self.rig.project_with_depth(flat[None], method="numpy")
        uv, z = uv[0], z[0]  # (V, P, 2), (V, P)
        parts = np.asarray(parts, np.int64)
        out = np.zeros((len(self._views), self.height, self.width), np.float32)
        for v in range(len(self._views)):
            m = np.zeros((self.height, self.width), np.uint8)
            for j in np.unique(parts):
                sel = (parts == j) & (z[v] > 0)
                if sel.sum() < 3:
                    continue
                pts = np.round((uv[v, sel] + 0.5) * 16).astype(np.int32)  # shift=4: 1/16 px
                pts = np.clip(pts, -(1 << 20), 1 << 20)
                hull = cv2.convexHull(pts)
                cv2.fillConvexPoly(m, hull, 255, lineType=cv2.LINE_AA, shift=4)
            f = m.astype(np.float32) / 255.0
            if blur_px > 0:
                f = cv2.GaussianBlur(f, (0, 0), blur_px)
            out[v] = f
        return out

    def _mask(self, view: _View, color: np.ndarray) -> np.ndarray:
        """Image-space mask of a segmentation canvas (Hc, Wc[, 3]) (non-zero = set)."""
        m = np.ascontiguousarray(color[..., 0] if color.ndim == 3 else color)
        if self.supersample > 1:
            m = cv2.resize(m, self._canvas1, interpolation=cv2.INTER_AREA)
            return view.nearest(m) >= 128
        return view.nearest(m) != 0
