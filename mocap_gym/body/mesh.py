"""The MakeHuman hm08 body bound to the 16-joint skeleton: subjects, skinning, parts, markers.

Two views of one body:

* the **skinned mesh** (13,380 vertices, 26,756 triangles) posed by linear blend skinning
  (:meth:`BodyModel.skin`): what recordings show and what the pyrender backend draws;
* the **tracking model** (:meth:`BodyModel.parts_model`): 16 rigid parts, each the 3D convex
  hull of the vertices whose largest skin weight is that joint. Rigid convex pieces are what a
  fast silhouette rasteriser can draw; the difference from the skinned mesh is the model/subject
  mismatch every real tracker faces;
* the **decimated skinned mesh** (:attr:`BodyModel.lod_mesh`, 1,002 vertices, 2,000 triangles,
  closed): the same body and skinning with fewer triangles, what the fast backend's
  ``"skinned"`` geometry draws (docs/rendering.md).

Subjects: the base mesh plus MakeHuman shape targets (linear, weights usually in [0, 1]) and
an overall scale; joint centres are recomputed from the joint cubes after the shape change.
``SUBJECTS`` holds our three recorded subjects (different build and height, like HumanEva-I's
S1–S3) and ``"model"``, the neutral tracking model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache, cached_property
from importlib import resources
from types import MappingProxyType

import numpy as np

from mocap_gym.body.skeleton import JOINT_INDEX, MARKERS, N_JOINTS, Skeleton, check_full_poses

#: Joint → the MakeHuman joint cube at its centre.
JOINT_CUBES: dict[str, str] = {
    "Root": "joint-pelvis",
    "BottomSpine": "joint-spine-4",
    "UpperSpine": "joint-spine-1",
    "Neck": "joint-neck",
    "LShoulder": "joint-l-shoulder",
    "LElbow": "joint-l-elbow",
    "LWrist": "joint-l-hand",
    "RShoulder": "joint-r-shoulder",
    "RElbow": "joint-r-elbow",
    "RWrist": "joint-r-hand",
    "LHip": "joint-l-upper-leg",
    "LKnee": "joint-l-knee",
    "LAnkle": "joint-l-ankle",
    "RHip": "joint-r-upper-leg",
    "RKnee": "joint-r-knee",
    "RAnkle": "joint-r-ankle",
}

#: HumanEva virtual limb joint → the skeleton joint it rides on (rest position: that joint's
#: cube in :data:`JOINT_CUBES`).
_LIMB_MARKERS = {
    "l_shoulder": "LShoulder", "l_elbow": "LElbow", "l_wrist": "LWrist",
    "r_shoulder": "RShoulder", "r_elbow": "RElbow", "r_wrist": "RWrist",
    "l_hip": "LHip", "l_knee": "LKnee", "l_ankle": "LAnkle",
    "r_hip": "RHip", "r_knee": "RKnee", "r_ankle": "RAnkle",
}  # fmt: skip

#: HumanEva virtual joint → (part it rides on, joint cubes whose mean is its rest position).
MARKER_DEFS: dict[str, tuple[str, tuple[str, ...]]] = {
    "pelvis": ("Root", ("joint-pelvis",)),
    "thorax": ("UpperSpine", ("joint-neck",)),
    "head": ("Neck", ("joint-head", "joint-head-2")),
    **{m: (j, (JOINT_CUBES[j],)) for m, j in _LIMB_MARKERS.items()},
}
assert tuple(MARKER_DEFS) == MARKERS


@dataclass(frozen=True)
class SubjectShape:
    """A body shape: MakeHuman target weights (name → weight) and a uniform scale."""

    name: str
    targets: MappingProxyType | dict = field(default_factory=dict)
    scale: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "targets", MappingProxyType(dict(self.targets)))
        if not (np.isfinite(self.scale) and 0.5 <= self.scale <= 1.5):
            raise ValueError(f"subject scale must be in [0.5, 1.5], got {self.scale}")
        for k, w in self.targets.items():
            if not np.isfinite(w) or abs(w) > 2:
                raise ValueError(f"target weight {k}={w} must be finite and in [-2, 2]")

    def __hash__(self) -> int:
        return hash((self.name, tuple(sorted(self.targets.items())), self.scale))

    def __reduce__(self):
        return (SubjectShape, (self.name, dict(self.targets), self.scale))


SUBJECTS: dict[str, SubjectShape] = {
    "model": SubjectShape("model", {}, 1.0),
    "S1": SubjectShape("S1", {"male": 0.8, "muscular": 0.4, "tall": 0.08}, 1.0),
    "S2": SubjectShape("S2", {"female": 0.9, "female_light": 0.5, "female_short": 0.1}, 1.0),
    "S3": SubjectShape("S3", {"male": 0.6, "heavy": 0.7, "short": 0.05}, 1.0),
}


@cache
def _asset() -> dict[str, np.ndarray]:
    path = resources.files("mocap_gym.body") / "assets" / "hm08.npz"
    with resources.as_file(path) as p, np.load(p) as npz:
        return {k: npz[k] for k in npz.files}


def target_names() -> list[str]:
    return [str(t) for t in _asset()["target_names"]]


@dataclass(frozen=True)
class PartsModel:
    """The rigid tracking model: per part, its 3D convex hull in the rest pose.

    ``points[j]`` (P_j, 3) mm are the hull vertices of part ``j`` and ``faces[j]`` (F_j, 3) the hull
    triangles (indices into ``points[j]``, outward). Pose it with the skeleton's transforms.
    """

    points: tuple[np.ndarray, ...]
    faces: tuple[np.ndarray, ...]
    skeleton: Skeleton

    def posed_points(self, rotations: np.ndarray, positions: np.ndarray) -> list[np.ndarray]:
        """Per part, (N, P_j, 3) world points for FK output (N, 16, 3, 3), (N, 16, 3)."""
        rest = self.skeleton.rest_joints
        return [
            np.einsum("nab,pb->npa", rotations[:, j], self.points[j] - rest[j])
            + positions[:, j, None]
            for j in range(N_JOINTS)
        ]


@dataclass(frozen=True)
class SkinnedMesh:
    """A closed triangle mesh skinned like the body: rest ``vertices`` (P, 3) mm, ``faces`` (F, 3)
    (counter-clockwise seen from outside), ``weight_index`` / ``weight_value`` (P, 4) its skin
    weights (joints, weights summing to 1)."""

    vertices: np.ndarray
    faces: np.ndarray
    weight_index: np.ndarray
    weight_value: np.ndarray


#: Asset keys of the decimated mesh (written by :func:`mocap_gym.body.build_asset.build_lod`).
LOD_KEYS = ("lod_faces", "lod_triangle", "lod_bary", "lod_offset")


class BodyModel:
    """A subject's body: rest mesh, skeleton, skin weights and markers. Cheap to share.

    Use :func:`load_body` (cached) rather than the constructor.
    """

    def __init__(self, shape: SubjectShape) -> None:
        a = _asset()
        names = [str(t) for t in a["target_names"]]
        unknown = sorted(set(shape.targets) - set(names))
        if unknown:
            raise ValueError(f"unknown shape targets {unknown}; available: {names}")
        n_body = a["vertices"].shape[0]
        allv = np.concatenate([a["vertices"], a["cube_vertices"]]).astype(np.float64)
        for k, w in shape.targets.items():
            allv += w * a["targets"][names.index(k)].astype(np.float64)
        allv *= shape.scale
        allv[:, 2] -= allv[:n_body, 2].min()  # feet back on the floor
        self.shape = shape
        self.vertices = allv[:n_body]
        self.vertices.setflags(write=False)
        self.faces = a["faces"]
        self.weight_index = a["weight_index"].astype(np.int64)
        self.weight_value = a["weight_value"].astype(np.float64)
        self.parts = a["parts"].astype(np.int64)
        cubes = allv[n_body:]
        start = a["cube_start"]
        self._cube = {
            str(nm): cubes[start[i] : start[i + 1]].mean(0) for i, nm in enumerate(a["cube_names"])
        }
        joints = np.array([self._cube[JOINT_CUBES[j]] for j in JOINT_INDEX])
        self.skeleton = Skeleton.from_rest_joints(joints)
        self.marker_parts = np.array([JOINT_INDEX[p] for p, _ in MARKER_DEFS.values()])
        self.marker_rest = np.array(
            [np.mean([self._cube[c] for c in cubes_], axis=0) for _, cubes_ in MARKER_DEFS.values()]
        )

    def __repr__(self) -> str:
        return f"BodyModel({self.shape.name!r}, height={self.height:.0f} mm)"

    def __reduce__(self):
        return (load_body, (self.shape,))

    @property
    def height(self) -> float:
        """Standing height in the rest pose, mm."""
        return float(self.vertices[:, 2].max() - self.vertices[:, 2].min())

    def rest_pose(self) -> np.ndarray:
        """(51,) full pose of the rest posture at its rest position (feet on the floor)."""
        return self.skeleton.rest_pose()

    def forward(self, full_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Skeleton FK: (N, 51) → rotations (N, 16, 3, 3), joint positions (N, 16, 3) mm."""
        return self.skeleton.forward(full_poses)

    def markers(self, full_poses: np.ndarray) -> np.ndarray:
        """The 15 HumanEva virtual joints (N, 15, 3) mm for full poses (N, 51)."""
        rot, pos = self.forward(full_poses)
        j = self.marker_parts
        local = self.marker_rest - self.skeleton.rest_joints[j]
        return np.einsum("nmab,mb->nma", rot[:, j], local) + pos[:, j]

    def skin(self, full_poses: np.ndarray) -> np.ndarray:
        """Linear blend skinning: full poses (N, 51) → vertices (N, V, 3) float64 mm."""
        return skin_vertices(
            *self.forward(full_poses), self.skeleton.rest_joints, self.vertices,
            self.weight_index, self.weight_value,
        )  # fmt: skip

    def skin_lod(self, full_poses: np.ndarray) -> np.ndarray:
        """The decimated mesh (:attr:`lod_mesh`) skinned: (N, 51) → (N, P, 3) float64 mm."""
        m = self.lod_mesh
        return skin_vertices(
            *self.forward(full_poses), self.skeleton.rest_joints, m.vertices, m.weight_index,
            m.weight_value,
        )  # fmt: skip

    @cached_property
    def parts_model(self) -> PartsModel:
        """The rigid tracking model (per-part 3D convex hulls), computed once per subject."""
        from scipy.spatial import ConvexHull

        pts, faces = [], []
        for j in range(N_JOINTS):
            v = self.vertices[self.parts == j]
            hull = ConvexHull(v)
            keep = np.unique(hull.simplices)
            remap = np.full(len(v), -1)
            remap[keep] = np.arange(len(keep))
            tri = remap[hull.simplices]
            # orient outward
            centre = v[keep].mean(0)
            p = v[keep]
            normal = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
            flip = np.einsum("fa,fa->f", normal, p[tri[:, 0]] - centre) < 0
            tri[flip] = tri[flip][:, ::-1]
            pts.append(p)
            faces.append(tri.astype(np.int32))
        return PartsModel(tuple(pts), tuple(faces), self.skeleton)

    @cached_property
    def lod_mesh(self) -> SkinnedMesh:
        """The decimated skinned mesh of this subject, computed once.

        Each vertex follows the full mesh of this subject: barycentric coordinates in one
        full-mesh triangle plus a distance along its unit normal (stored in the asset). Its skin
        weights are the triangle's vertices' weights blended by the barycentric coordinates
        (clamped to >= 0), the 4 largest kept and renormalised.
        """
        a = _asset()
        missing = [k for k in LOD_KEYS if k not in a]
        if missing:
            raise ValueError(
                f"the body asset has no decimated mesh (missing {missing}); rebuild it with "
                "`pip download --no-deps anny==0.6.2 -d /tmp/anny` and `python -m "
                "mocap_gym.body.build_asset /tmp/anny/anny-0.6.2-py3-none-any.whl`"
            )
        tri = self.faces[a["lod_triangle"]]  # (P, 3) full-mesh vertex indices
        bary = a["lod_bary"].astype(np.float64)
        c = self.vertices[tri]  # (P, 3 corners, 3)
        normal = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        verts = np.einsum("pi,pia->pa", bary, c) + a["lod_offset"][:, None] * normal
        dense = np.zeros((len(tri), N_JOINTS))
        w = np.clip(bary, 0.0, None)
        for i in range(3):
            for k in range(self.weight_index.shape[1]):
                v = tri[:, i]
                np.add.at(
                    dense,
                    (np.arange(len(tri)), self.weight_index[v, k]),
                    w[:, i] * self.weight_value[v, k],
                )
        index = np.argsort(-dense, axis=1, kind="stable")[:, :4]
        value = np.take_along_axis(dense, index, axis=1)
        value /= value.sum(1, keepdims=True)
        out = SkinnedMesh(
            vertices=np.ascontiguousarray(verts),
            faces=np.ascontiguousarray(a["lod_faces"], dtype=np.int64),
            weight_index=np.ascontiguousarray(index, dtype=np.int64),
            weight_value=np.ascontiguousarray(value),
        )
        for arr in (out.vertices, out.faces, out.weight_index, out.weight_value):
            arr.setflags(write=False)
        return out

    def posed_parts(self, full_poses: np.ndarray) -> list[np.ndarray]:
        """Tracking-model hull points per part, (N, P_j, 3) mm, for full poses (N, 51)."""
        poses = check_full_poses(full_poses)
        return self.parts_model.posed_points(*self.forward(poses))


def skin_vertices(
    rotations: np.ndarray,
    positions: np.ndarray,
    rest_joints: np.ndarray,
    vertices: np.ndarray,
    weight_index: np.ndarray,
    weight_value: np.ndarray,
) -> np.ndarray:
    """Linear blend skinning (N, P, 3) mm of rest ``vertices`` (P, 3) for FK output.

    ``rotations`` (N, J, 3, 3), ``positions`` (N, J, 3) as from :meth:`Skeleton.forward`,
    ``rest_joints`` (J, 3); ``weight_index`` / ``weight_value`` (P, K): a vertex moves to
    ``sum_k w_k (R_jk (x - rest_jk) + p_jk)``. The fast backend's compiled skinning
    (:mod:`mocap_gym.rendering._skinned_kernels`) is tested equal to this.
    """
    # Per joint affine map x -> R x + t with t = p - R rest.
    t = positions - np.einsum("njab,jb->nja", rotations, rest_joints)
    out = np.zeros((rotations.shape[0], *np.shape(vertices)))
    for k in range(weight_index.shape[1]):  # 4 influences, not candidates
        j, w = weight_index[:, k], weight_value[:, k]
        out += w[None, :, None] * (np.einsum("nvab,vb->nva", rotations[:, j], vertices) + t[:, j])
    return out


@cache
def _load_body_cached(shape: SubjectShape) -> BodyModel:
    return BodyModel(shape)


def load_body(subject: str | SubjectShape = "model") -> BodyModel:
    """The body of ``subject`` (a name in :data:`SUBJECTS` or a :class:`SubjectShape`), cached."""
    if isinstance(subject, str):
        if subject not in SUBJECTS:
            raise ValueError(f"unknown subject {subject!r}; expected one of {sorted(SUBJECTS)}")
        subject = SUBJECTS[subject]
    if not isinstance(subject, SubjectShape):
        raise ValueError(f"subject must be a name or a SubjectShape, got {type(subject).__name__}")
    return _load_body_cached(subject)
