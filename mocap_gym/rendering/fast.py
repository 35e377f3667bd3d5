"""The fast CPU silhouette backend (``"fast"``, the default): numba scan-line spans of part hulls.

It draws the rigid tracking model (:attr:`mocap_gym.body.mesh.BodyModel.parts_model`, 16 convex
hulls) and computes the counts the fitness needs (``|M|``, ``|M ∧ F|`` per candidate and
camera) without materialising a mask. Everything for a batch of N candidates runs in one compiled
call (:mod:`mocap_gym.rendering._fast_kernels`, single-threaded, ``nogil``):

* forward kinematics (the maths of :meth:`~mocap_gym.body.skeleton.Skeleton.forward`);
* per camera and part, the part's contour (edges between front- and back-facing hull faces seen
  from the camera centre); only the contour's vertices are projected, with Bouguet distortion;
* the contour edges are scan-converted into one span per image row; the 16 parts' spans are
  merged per row and summed against the foreground's per-row prefix sums.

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
``geometry``       str         "parts"    only ``"parts"`` (rigid convex pieces)
``tolerance_mm``   float       0.5        hull decimation tolerance (0 = exact hulls);
                                          0.5 mm: IoU ≈ 0.999 vs exact, ~15% faster
``near``           float       10.0       near plane, mm
=================  ==========  =========  ===================================================
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from mocap_gym.body.mesh import BodyModel
from mocap_gym.body.skeleton import PARENTS, check_full_poses
from mocap_gym.fitness.silhouette import Foreground
from mocap_gym.rendering import _fast_kernels as K
from mocap_gym.rendering._hulls import PackedHulls, pack_hulls
from mocap_gym.rendering.base import SilhouetteRenderer

__all__ = ["FastRenderer"]


class FastRenderer(SilhouetteRenderer):
    """Fast CPU renderer of the rigid tracking model; see the module docstring."""

    name: ClassVar[str] = "fast"
    GEOMETRIES: ClassVar[tuple[str, ...]] = ("parts",)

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
        # planes as separate contiguous arrays (vectorised side tests); half-edge helpers:
        # destination, rotation about the origin (next of twin) and the twin's face
        pl = [np.ascontiguousarray(h.planes[:, i]) for i in range(4)]
        he = np.arange(len(h.he_twin))
        nxt = he - he % 3 + (he % 3 + 1) % 3
        twin = h.he_twin.astype(np.int64)  # part-local; a part's half-edges start at 3 f0
        he_dest = h.he_origin[nxt]
        tw_next = twin - twin % 3 + (twin % 3 + 1) % 3
        he_rot = tw_next.astype(np.int32)
        he_tface = (twin // 3).astype(np.int32)
        #: per camera and part, the last start vertex of the contour walk: a cache only (any
        #: valid vertex gives the same result), so concurrent calls from threads stay correct
        self._start_cache = np.zeros((n_cams, len(h.point_start) - 1), dtype=np.int64)
        self._geom = (
            h.points, h.point_start, *pl, h.face_start, h.edges, h.edge_start, h.spheres,
            h.he_origin, he_dest.astype(np.int32), he_rot, he_tface, h.vert_he, self._start_cache,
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
    def render(self, full_poses: np.ndarray) -> np.ndarray:
        """Silhouettes (N, V, H, W) bool of full poses (N, 51) (mm, radians)."""
        poses = check_full_poses(full_poses)
        masks = np.zeros((len(poses), *self.image_shape), dtype=np.bool_)
        K.render_kernel(*self._args(poses), masks)
        return masks

    def counts(
        self, full_poses: np.ndarray, fg: Foreground, *, _upto: int = K.STAGE_ALL
    ) -> np.ndarray:
        """(N, V, 2) int64: ``|M|`` and ``|M ∧ F|`` per candidate and camera, no mask drawn."""
        poses = check_full_poses(full_poses)
        self._check_fg(fg)
        out = np.empty((len(poses), self.image_shape[0], 2), dtype=np.int64)
        K.counts_kernel(*self._args(poses), fg.row_prefix, out, _upto)
        return out

    def fitness(self, full_poses: np.ndarray, fg: Foreground) -> np.ndarray:
        """The paper's fitness (N,) in [0, 1] (eq. 4–5, edge cases of :mod:`mocap_gym.fitness`)."""
        c = self.counts(full_poses, fg)
        out = np.empty(len(c))
        K.fitness_kernel(c, fg.area, out)
        return out

    def forward(self, full_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The kernel's FK (N, 16, 3, 3), (N, 16, 3) mm, for tests against the skeleton's."""
        poses = check_full_poses(full_poses)
        n, nj = len(poses), len(self._parents)
        rot, pos = np.empty((n, nj, 3, 3)), np.empty((n, nj, 3))
        K.fk_kernel(poses, self._frames, self._offsets, self._parents, rot, pos)
        return rot, pos
