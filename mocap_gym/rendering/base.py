"""The silhouette renderer interface shared by every backend.

A renderer turns a batch of N full poses (N, 51) into per-camera silhouettes of a body model
seen by a camera rig. Backends implement :meth:`SilhouetteRenderer.render` (masks) and may
override :meth:`SilhouetteRenderer.counts`, the only thing the fitness needs: per candidate and
camera the model area ``|M|`` and the overlap ``|M ∧ F|`` with a frame's foreground, without
materialising every mask.

``geometry`` selects what is drawn: ``"parts"``, the rigid tracking model (per-part convex hulls,
:attr:`mocap_gym.body.mesh.BodyModel.parts_model`), or ``"skinned"``, the linear-blend-skinned
MakeHuman mesh (the full mesh in the pyrender backend, its 2,000-triangle decimation
:attr:`mocap_gym.body.mesh.BodyModel.lod_mesh` in the fast backend). Backends say which they
support in ``GEOMETRIES``; an unknown name is a ``ValueError`` listing them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from mocap_gym.body.mesh import BodyModel
from mocap_gym.body.skeleton import check_full_poses
from mocap_gym.fitness.silhouette import candidate_fitness
from mocap_gym.rendering.foreground import Foreground


class SilhouetteRenderer(ABC):
    """Base class: ``render(poses) -> (N, V, H, W) bool``, ``counts(poses, fg) -> (N, V, 2)``."""

    name: ClassVar[str] = "base"
    GEOMETRIES: ClassVar[tuple[str, ...]] = ("parts",)

    def __init__(self, rig, body: BodyModel, geometry: str = "parts") -> None:
        if geometry not in self.GEOMETRIES:
            raise ValueError(
                f"unknown geometry {geometry!r} for backend {self.name!r}; valid geometries: "
                f"{list(self.GEOMETRIES)}"
            )
        self.rig = rig
        self.body = body
        self.geometry = geometry

    @property
    def image_shape(self) -> tuple[int, int, int]:
        """(V, H, W) of the rig; every camera of one rig must share the image size."""
        sizes = {(c.height, c.width) for c in self.rig.cameras}
        if len(sizes) != 1:
            raise ValueError(f"all cameras of a rig must have one image size, got {sorted(sizes)}")
        h, w = sizes.pop()
        return len(self.rig.cameras), h, w

    @abstractmethod
    def render(self, full_poses: np.ndarray) -> np.ndarray:
        """Silhouettes (N, V, H, W) bool of full poses (N, 51)."""

    def counts(self, full_poses: np.ndarray, fg: Foreground) -> np.ndarray:
        """(N, V, 2) int64: ``|M|`` and ``|M ∧ F|`` per candidate and camera."""
        masks = self.render(full_poses)
        if masks.shape[1:] != fg.shape:
            raise ValueError(f"foreground {fg.shape} does not match the rig {masks.shape[1:]}")
        area = masks.sum(axis=(2, 3))
        overlap = (masks & fg.masks[None]).sum(axis=(2, 3))
        return np.stack([area, overlap], axis=-1).astype(np.int64)

    def fitness(
        self, full_poses: np.ndarray, fg: Foreground, kind: str = "silhouette"
    ) -> np.ndarray:
        """The fitness (N,) in [0, 1] of full poses (N, 51) against a frame's masks.

        :meth:`counts`, then :func:`mocap_gym.fitness.candidate_fitness` of ``kind``
        (``"silhouette"``: the paper's eq. 4–5; ``"xor"``: differing pixels over W·H).
        """
        c = self.counts(check_full_poses(full_poses), fg)
        _, h, w = self.image_shape
        return candidate_fitness(c, fg.area, kind=kind, image_area=h * w)

    def close(self) -> None:
        """Release backend resources (GL contexts); the renderer is unusable afterwards."""
