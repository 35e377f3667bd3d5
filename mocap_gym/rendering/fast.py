"""The fast CPU silhouette backend (``"fast"``, the default): numba scan-line spans.

Two geometries, by name (:data:`GEOMETRIES`):

* ``"parts"`` (the default): the rigid tracking model
  (:attr:`mocap_gym.body.mesh.BodyModel.parts_model`, 16 convex hulls), below;
* ``"skinned"``: the decimated skinned mesh (:attr:`mocap_gym.body.mesh.BodyModel.lod_mesh`,
  2,000 triangles, linear blend skinning per candidate), rasterised from its contour edges by
  winding number (:mod:`mocap_gym.rendering._skinned_kernels`). It bends at the joints and keeps
  the body's concavities, so it is much closer to the full skinned mesh that the pyrender backend
  draws (their IoU against it: docs/rendering.md).

Both compute the counts the fitness needs (``|M|``, ``|M ∧ F|`` per candidate and camera)
without materialising a mask, with the same coverage rule (below). For ``"parts"`` everything
for a batch of N candidates runs in one compiled call (:mod:`mocap_gym.rendering._fast_kernels`,
single-threaded, ``nogil``):

* forward kinematics (the maths of :meth:`~mocap_gym.body.skeleton.Skeleton.forward`);
* per camera and part, the part's contour (edges between front- and back-facing hull faces seen
  from the camera centre); only the contour's vertices are projected, with Bouguet distortion;
* the contour edges are scan-converted into one span per image row, set as bits (64 columns a
  word; the union of the 16 parts for free), counted with popcount, and against the
  foreground's bits;
* with :meth:`FastRenderer.fitness`, eq. 4–5 of the counts (bit-identical to
  :func:`mocap_gym.fitness.fitness_from_counts` and the mean over cameras).

Coverage rule (identical in :meth:`FastRenderer.render` and :meth:`FastRenderer.counts`): pixel
``(row y, column x)``, centre at integer coordinates (OpenCV convention), is covered when its
centre lies inside the projected part, with the top-left convention on the boundary: rows
``ceil(ymin) <= y < ceil(ymax)``, columns ``ceil(xl) <= x < ceil(xr)``. This is what an exact
rasteriser (OpenGL) does, so areas are not inflated as by OpenCV's inclusive fill.

Near plane: a part with any hull vertex at depth ``<= near`` mm in a camera is **dropped** in that
camera (not drawn), rather than clipped; the rest of the body is still drawn. Projections are
clipped to the image, so a body partly or wholly outside it is handled.

The projected outline uses straight edges between distorted vertices, i.e. the polygon of the
distorted contour (equal to the hull of the distorted points up to the sub-pixel bending of a
mild lens); ``tolerance_mm`` > 0 draws an inner approximation of each hull (see
:mod:`mocap_gym.rendering._hulls`), 0 the exact hulls.

Arguments
---------
=================  ==========  =========  ===================================================
name               type        default    meaning
=================  ==========  =========  ===================================================
``rig``            CameraRig   —          cameras (all of one image size)
``body``           BodyModel   —          the tracking model's subject
``geometry``       str         "parts"    ``"parts"`` (rigid convex pieces) or ``"skinned"``
``tolerance_mm``   float       0.5        ``"parts"``: hull decimation tolerance (0 = exact);
                                          (accuracy and speed: docs/rendering.md)
``near``           float       10.0       near plane, mm
=================  ==========  =========  ===================================================
"""

from __future__ import annotations

import threading
from typing import ClassVar

import numpy as np

from mocap_gym.body._kernels import fk_kernel
from mocap_gym.body.mesh import BodyModel
from mocap_gym.body.skeleton import PARENTS, check_full_poses
from mocap_gym.rendering import _fast_kernels as K
from mocap_gym.rendering import _skinned_kernels as SK
from mocap_gym.rendering._hulls import PackedHulls, pack_hulls
from mocap_gym.rendering.base import SilhouetteRenderer
from mocap_gym.rendering.foreground import Foreground

__all__ = ["GEOMETRIES", "FastRenderer", "mesh_edges"]

#: The geometries the fast backend draws (``make_renderer("fast", rig, body, geometry=...)``).
GEOMETRIES: tuple[str, ...] = ("parts", "skinned")


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """(E, 4) int64 edges ``a, b, f, g`` of a closed, consistently wound mesh (F, 3).

    ``a -> b`` runs in face ``f`` and ``b -> a`` in face ``g``; each edge once. ValueError unless
    every directed edge occurs once and its reverse once (a closed 2-manifold).
    """
    tri = np.asarray(faces, dtype=np.int64)
    a = tri.T.reshape(-1)
    b = np.roll(tri, -1, axis=1).T.reshape(-1)
    face = np.tile(np.arange(len(tri)), 3)
    n = int(tri.max()) + 1
    key, rkey = a * n + b, b * n + a
    order = np.argsort(key, kind="stable")
    pos = np.searchsorted(key[order], rkey)
    pos = np.minimum(pos, len(key) - 1)
    twin = order[pos]
    if len(np.unique(key)) != len(key) or np.any(key[twin] != rkey):
        raise ValueError("mesh must be a closed, consistently wound 2-manifold triangulation")
    one = a < b
    return np.stack([a[one], b[one], face[one], face[twin[one]]], axis=1)


#: placeholders of the kernels' optional outputs (no masks painted, no fitness computed)
_NO_MASKS = np.zeros((1, 1, 1, 1), dtype=np.bool_)
_NO_AREA = np.zeros(1, dtype=np.int64)
_NO_FIT = np.zeros(0)
_NO_PER_CAM = np.zeros((0, 1))


class FastRenderer(SilhouetteRenderer):
    """Fast CPU renderer of the tracking model, ``"parts"`` or ``"skinned"``; see the module docstring."""

    name: ClassVar[str] = "fast"
    GEOMETRIES: ClassVar[tuple[str, ...]] = GEOMETRIES

    def __init__(
        self,
        rig,
        body: BodyModel,
        geometry: str = "parts",
        *,
        tolerance_mm: float = 0.5,
        near: float = 10.0,
    ) -> None:
        super().__init__(rig, body, geometry)
        if not (np.isfinite(tolerance_mm) and tolerance_mm >= 0):
            raise ValueError(f"tolerance_mm must be finite and >= 0, got {tolerance_mm}")
        if self.image_shape[1] > 32767 or self.image_shape[2] > 32767:
            raise ValueError(f"images up to 32767 pixels a side, got {self.image_shape[1:]}")
        if not (np.isfinite(near) and near > 0):
            raise ValueError(f"near must be a positive distance in mm, got {near}")
        self.tolerance_mm = float(tolerance_mm)
        self.near = float(near)
        self._no_fg: Foreground | None = None  # an empty foreground, for render()
        self._tls = threading.local()  # per-thread scratch
        n_cams, self.height, self.width = self.image_shape
        sk = body.skeleton
        self._frames = np.ascontiguousarray(sk.frames, dtype=np.float64)
        self._offsets = np.ascontiguousarray(sk.offsets, dtype=np.float64)
        self._parents = np.ascontiguousarray(PARENTS, dtype=np.int64)
        self._rest = np.ascontiguousarray(sk.rest_joints, dtype=np.float64)
        self.hulls: PackedHulls = pack_hulls(body.parts_model.points, self.tolerance_mm)
        h = self.hulls
        self._max_p = int(np.diff(h.point_start).max())
        self._max_f = int(np.diff(h.face_start).max())
        self._max_e = int(np.diff(h.edge_start).max())
        self._cam = (
            np.ascontiguousarray(rig.R, dtype=np.float64),
            np.ascontiguousarray(rig.T, dtype=np.float64),
            np.ascontiguousarray(rig.fc, dtype=np.float64),
            np.ascontiguousarray(rig.cc, dtype=np.float64),
            np.ascontiguousarray(rig.alpha_c, dtype=np.float64),
            np.ascontiguousarray(rig.kc, dtype=np.float64),
        )
        if geometry == "skinned":
            mesh = body.lod_mesh
            self._mesh = (
                mesh.vertices, mesh.weight_index, mesh.weight_value, mesh.faces,
                mesh_edges(mesh.faces).astype(np.uint32),  # unsigned: indexing needs no wrap-around
            )  # fmt: skip
            self._centres = np.ascontiguousarray(rig.centers, dtype=np.float64)
            return
        # planes as separate contiguous arrays (vectorised side tests); half-edge tables with
        # global indices (half-edge 3 f + c of face f runs from corner c to corner c + 1), as
        # uint32 so that the compiled walk indexes without negative-index wrap-around: the next
        # half-edge in the same face, the vertex it runs to, the rotation about its origin (next
        # of twin), the twin's face, and one half-edge leaving each vertex
        pl = [np.ascontiguousarray(h.planes[:, i]) for i in range(4)]
        he_part = np.repeat(np.arange(h.n_parts), 3 * np.diff(h.face_start))
        h0 = 3 * h.face_start[he_part]  # the part's first half-edge
        he = np.arange(len(h.he_twin))
        nxt = he - he % 3 + (he % 3 + 1) % 3
        twin = h0 + h.he_twin.astype(np.int64)
        u32 = np.uint32
        he_next = nxt.astype(u32)
        he_dest = (h.point_start[he_part] + h.he_origin)[nxt].astype(u32)
        he_rot = (twin - twin % 3 + (twin % 3 + 1) % 3).astype(u32)
        he_tface = (twin // 3).astype(u32)
        v_part = np.repeat(np.arange(h.n_parts), np.diff(h.point_start))
        vert_he = (3 * h.face_start[v_part] + h.vert_he).astype(u32)
        #: per camera and part, the last start vertex of the contour walk (a global vertex
        #: index): a cache only (any valid vertex gives the same result), so concurrent calls
        #: from threads stay correct
        self._start_cache = np.tile(h.point_start[:-1].astype(u32), (n_cams, 1))
        self._geom = (
            h.points, h.point_start, *pl, h.face_start, h.edges, h.edge_start, h.spheres,
            he_next, he_dest, he_rot, he_tface, vert_he, self._start_cache,
            self._max_p, self._max_f, self._max_e,
        )  # fmt: skip

    # ------------------------------------------------------------------ helpers
    def _args(self, poses: np.ndarray) -> tuple:
        return (
            poses, self._frames, self._offsets, self._parents, self._rest,
            *self._cam, self.width, self.height, self.near, *self._geom,
        )  # fmt: skip

    def _check_fg(self, fg: Foreground) -> None:
        if not isinstance(fg, Foreground):
            raise ValueError(f"fg must be a Foreground, got {type(fg).__name__}")
        if fg.shape != self.image_shape:
            raise ValueError(
                f"foreground of shape {fg.shape} does not match the rig (V, H, W) = "
                f"{self.image_shape}"
            )

    # ------------------------------------------------------------------ interface
    def _kernel(
        self, poses, fg, out, masks, paint: bool, upto: int, fit=None, per_cam=None
    ) -> bool:
        """One compiled call: counts against ``fg`` (None: an empty foreground) into ``out``,
        with ``paint`` masks into ``masks``, and with ``fit`` (N,) the fitness of the counts
        (per camera into ``per_cam``). False when a pose was not finite (nothing computed)."""
        if fit is None:
            fg_area, fit, per_cam = _NO_AREA, _NO_FIT, _NO_PER_CAM
        else:
            fg_area = fg.area
        if self.geometry == "skinned":
            return SK.skinned_kernel(
                poses, self._frames, self._offsets, self._parents, self._rest, *self._cam,
                self._centres, self.width, self.height, self.near, *self._mesh,
                self._empty_fg().row_prefix if fg is None else fg.row_prefix, out, masks, paint,
                upto, fg_area, fit, per_cam, *self._winding_scratch(),
            )  # fmt: skip
        return K.parts_kernel(
            *self._args(poses), self._empty_fg().row_bits if fg is None else fg.row_bits, out,
            masks, paint, upto, fg_area, fit, per_cam,
        )  # fmt: skip

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_tls")  # per-thread scratch: not pickled, made again where needed
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._tls = threading.local()

    def _winding_scratch(self) -> tuple[np.ndarray, np.ndarray]:
        """The skinned scan's zeroed scratch (winding increments, flagged columns), one pair per
        renderer and thread (the kernel leaves it zero; threads never share one)."""
        pair = getattr(self._tls, "winding", None)
        if pair is None:
            pair = (
                np.zeros((self.height, self.width + 1), dtype=np.int16),
                np.zeros((self.height, (self.width + 64) // 64), dtype=np.uint64),
            )
            self._tls.winding = pair
        return pair

    def _empty_fg(self) -> Foreground:
        if self._no_fg is None:
            self._no_fg = Foreground(np.zeros(self.image_shape, dtype=np.bool_))
        return self._no_fg

    def render(self, full_poses: np.ndarray) -> np.ndarray:
        """Silhouettes (N, V, H, W) bool of full poses (N, 51) (mm, radians)."""
        poses = check_full_poses(full_poses)
        masks = np.zeros((len(poses), *self.image_shape), dtype=np.bool_)
        out = np.empty((len(poses), self.image_shape[0], 2), dtype=np.int64)
        self._kernel(poses, None, out, masks, True, K.STAGE_ALL)
        return masks

    def counts(
        self, full_poses: np.ndarray, fg: Foreground, *, _upto: int = K.STAGE_ALL
    ) -> np.ndarray:
        """(N, V, 2) int64: ``|M|`` and ``|M ∧ F|`` per candidate and camera, no mask drawn."""
        poses = check_full_poses(full_poses)
        self._check_fg(fg)
        out = np.empty((len(poses), self.image_shape[0], 2), dtype=np.int64)
        self._kernel(poses, fg, out, _NO_MASKS, False, _upto)
        return out

    def fitness(
        self, full_poses: np.ndarray, fg: Foreground, kind: str = "silhouette"
    ) -> np.ndarray:
        """The fitness (N,) of full poses (N, 51) against ``fg``: :meth:`counts`, then eq. 4–5.

        For ``kind="silhouette"`` eq. 4 and the mean over cameras (eq. 5) are computed in the
        same compiled call as the counts
        (:func:`mocap_gym.fitness._kernels.silhouette_into`), with the float operations of
        :func:`mocap_gym.fitness.candidate_fitness`, so the values are
        identical to the base class's; the poses' finiteness is checked there as well. This is
        the path :meth:`mocap_gym.problem.frame.SequenceProblem.score` takes.
        """
        if kind != "silhouette":
            return super().fitness(full_poses, fg, kind)
        poses = full_poses
        if not (
            type(poses) is np.ndarray
            and poses.dtype == np.float64
            and poses.ndim == 2
            and poses.shape[1] == 51
        ):
            poses = check_full_poses(poses)
        self._check_fg(fg)
        n, nv = len(poses), self.image_shape[0]
        out = np.empty((n, nv, 2), dtype=np.int64)
        fit = np.empty(n)
        per_cam = np.empty((n, nv))
        if not self._kernel(poses, fg, out, _NO_MASKS, False, K.STAGE_ALL, fit, per_cam):
            check_full_poses(poses)  # raises: a pose is not finite
        return fit if nv < 8 else per_cam.mean(axis=1)

    def forward(self, full_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The kernel's FK (N, 16, 3, 3), (N, 16, 3) mm, for tests against the skeleton's."""
        poses = check_full_poses(full_poses)
        n, nj = len(poses), len(self._parents)
        rot, pos = np.empty((n, nj, 3, 3)), np.empty((n, nj, 3))
        fk_kernel(poses, self._frames, self._offsets, self._parents, rot, pos)
        return rot, pos
