"""DOF layouts (paper Table 1) as data, the search radius per DOF, and the 6-step hierarchy.

A *full pose* is the (51,) vector ``Tx, Ty, Tz`` (mm) followed by ``rx, ry, rz`` (radians) of
each joint in :data:`~mocap_gym.body.skeleton.JOINTS` order. A *layout* selects a subset of
those 51 entries; the others stay at a base pose (the rest angles, i.e. 0, by default).

=========== ========================== ========================== ==========================
joint       51 DOF                     39 DOF (Table 1)           28 DOF
=========== ========================== ========================== ==========================
Root        tx ty tz rx ry rz          tx ty tz rx ry rz          tx ty tz rx ry rz
BottomSpine rx ry rz                   rx ry rz                   rx ry rz
UpperSpine  rx ry rz                   rx ry rz                   —
Neck        rx ry rz                   rx ry rz                   rx ry rz
Shoulders   rx ry rz                   rx ry rz                   rx ry rz
Elbows      rx ry rz                   ry                         ry
Wrists      rx ry rz                   ry rz                      —
Hips        rx ry rz                   rx ry rz                   rx ry rz
Knees       rx ry rz                   rx                         rx
Ankles      rx ry rz                   rx ry                      —
=========== ========================== ========================== ==========================

Search radius (paper §3.3): 0.5 rad for every rotation (the paper's); 100 mm for each translation
(the paper does not give one: at 60 Hz a walking subject moves about 25 mm a frame and a fast
boxing step under 60 mm, so 100 mm covers the motion with margin). Both are arguments.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mocap_gym.body.skeleton import JOINT_INDEX, JOINTS, N_JOINTS

AXES = ("tx", "ty", "tz", "rx", "ry", "rz")
N_FULL = 3 + 3 * N_JOINTS
ROTATION_RADIUS = 0.5  # rad, paper §3.3
TRANSLATION_RADIUS = 100.0  # mm, our choice (see module docstring)

_ALL = "rx ry rz"
#: The layouts' table: joint → the axes the layout optimises. Pure data.
LAYOUT_TABLE: dict[str, dict[str, str]] = {
    "51": {j: ("tx ty tz " + _ALL if j == "Root" else _ALL) for j in JOINTS},
    "39": {
        "Root": "tx ty tz rx ry rz",
        "BottomSpine": _ALL,
        "UpperSpine": _ALL,
        "Neck": _ALL,
        "LShoulder": _ALL,
        "LElbow": "ry",
        "LWrist": "ry rz",
        "RShoulder": _ALL,
        "RElbow": "ry",
        "RWrist": "ry rz",
        "LHip": _ALL,
        "LKnee": "rx",
        "LAnkle": "rx ry",
        "RHip": _ALL,
        "RKnee": "rx",
        "RAnkle": "rx ry",
    },
    "28": {
        "Root": "tx ty tz rx ry rz",
        "BottomSpine": _ALL,
        "Neck": _ALL,
        "LShoulder": _ALL,
        "LElbow": "ry",
        "RShoulder": _ALL,
        "RElbow": "ry",
        "LHip": _ALL,
        "LKnee": "rx",
        "RHip": _ALL,
        "RKnee": "rx",
    },
}
LAYOUT_ALIASES = {"full": "51", "dof51": "51", "dof39": "39", "dof28": "28"}

#: The paper's 6-step hierarchy (§3.3): step name → joints whose DOF the step optimises.
PAPER_HIERARCHY: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("root", ("Root",)),
    ("torso_head", ("BottomSpine", "UpperSpine", "Neck")),
    ("left_arm", ("LShoulder", "LElbow", "LWrist")),
    ("right_arm", ("RShoulder", "RElbow", "RWrist")),
    ("left_leg", ("LHip", "LKnee", "LAnkle")),
    ("right_leg", ("RHip", "RKnee", "RAnkle")),
)


#: The partitions the authors' PSAPF anneals, in order (``src/algorithms/ann/psapf.cpp``): the
#: global position and the torso and head, the left arm, the right arm, the left arm *again*, the
#: right knee, the left knee. Hips, wrists and ankles are in none: PSAPF never diffuses them.
MMOCAP_PSAPF_PARTITIONS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("global_torso_head", ("Root", "BottomSpine", "UpperSpine", "Neck")),
    ("left_arm", ("LShoulder", "LElbow")),
    ("right_arm", ("RShoulder", "RElbow")),
    ("left_arm_again", ("LShoulder", "LElbow")),
    ("right_knee", ("RKnee",)),
    ("left_knee", ("LKnee",)),
)

#: PSAPF partition sets by name: ``"hierarchy"`` (None: the algorithm's hierarchy, by default the
#: paper's six steps) or ``"mmocap"`` (:data:`MMOCAP_PSAPF_PARTITIONS`).
PSAPF_PARTITION_SETS: dict[str, tuple[tuple[str, tuple[str, ...]], ...] | None] = {
    "hierarchy": None,
    "mmocap": MMOCAP_PSAPF_PARTITIONS,
}


def full_index(joint: str, axis: str) -> int:
    """Index of ``(joint, axis)`` in the (51,) full pose."""
    if axis in ("tx", "ty", "tz"):
        if joint != "Root":
            raise ValueError(f"only Root has translations, got {joint}.{axis}")
        return "xyz".index(axis[1])
    return 3 + 3 * JOINT_INDEX[joint] + "xyz".index(axis[1])


@dataclass(frozen=True)
class DofLayout:
    """A selection of the full pose's DOF. Build with :func:`get_layout`.

    Attributes: ``name``; ``dofs`` the (joint, axis) pairs in order; ``index`` (D,) their
    positions in the full pose; ``radius`` (D,) the search radius (rad or mm).
    """

    name: str
    dofs: tuple[tuple[str, str], ...]
    index: np.ndarray = field(repr=False)
    radius: np.ndarray = field(repr=False)

    @property
    def dim(self) -> int:
        return len(self.dofs)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(f"{j}.{a}" for j, a in self.dofs)

    def to_full(self, x: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """Layout vectors (N, D) or (D,) → full poses (N, 51) / (51,).

        DOF outside the layout are taken from ``base`` ((51,) or (N, 51); zeros by default).
        """
        x = np.asarray(x, dtype=np.float64)
        single = x.ndim == 1
        xb = x[None] if single else x
        if xb.ndim != 2 or xb.shape[1] != self.dim:
            raise ValueError(
                f"layout {self.name!r} vectors must have shape (N, {self.dim}), got {x.shape}"
            )
        out = np.zeros((xb.shape[0], N_FULL))
        if base is not None:
            b = np.asarray(base, dtype=np.float64)
            if b.shape not in ((N_FULL,), (xb.shape[0], N_FULL)):
                raise ValueError(f"base must be ({N_FULL},) or (N, {N_FULL}), got {b.shape}")
            out[:] = b
        out[:, self.index] = xb
        return out[0] if single else out

    def from_full(self, full: np.ndarray) -> np.ndarray:
        """Full poses (N, 51) or (51,) → layout vectors (N, D) / (D,) (drops the other DOF)."""
        full = np.asarray(full, dtype=np.float64)
        if full.shape[-1] != N_FULL or full.ndim not in (1, 2):
            raise ValueError(f"full poses must be ({N_FULL},) or (N, {N_FULL}), got {full.shape}")
        return full[..., self.index]

    def project(self, full: np.ndarray) -> np.ndarray:
        """Full poses with the DOF outside this layout set to 0 (the rest angle)."""
        return self.to_full(self.from_full(full))

    def blocks(
        self, hierarchy: tuple[tuple[str, tuple[str, ...]], ...] = PAPER_HIERARCHY
    ) -> list[np.ndarray]:
        """Index arrays into this layout's vector, one per hierarchy step (empty steps dropped).

        Every DOF of the layout must belong to exactly one step.
        """
        out = partition_blocks(self, hierarchy, what="hierarchy step")
        seen = np.bincount(np.concatenate([np.zeros(0, dtype=np.int64), *out]), minlength=self.dim)
        if np.any(seen != 1):
            bad = [self.labels[i] for i in np.flatnonzero(seen != 1)]
            raise ValueError(f"hierarchy must cover each DOF exactly once; these are not: {bad}")
        return out


def partition_blocks(
    layout: DofLayout,
    partitions: tuple[tuple[str, tuple[str, ...]], ...],
    what: str = "partition",
) -> list[np.ndarray]:
    """Index arrays into ``layout``'s vector, one per partition (empty ones dropped). Unlike
    :meth:`DofLayout.blocks`, partitions may repeat a DOF or leave one out (PSAPF)."""
    joint_of = np.array([JOINT_INDEX[j] for j, _ in layout.dofs])
    out = []
    for name, joints in partitions:
        unknown = [j for j in joints if j not in JOINT_INDEX]
        if unknown:
            raise ValueError(f"{what} {name!r} names unknown joints {unknown}")
        idx = np.flatnonzero(np.isin(joint_of, [JOINT_INDEX[j] for j in joints]))
        if idx.size:
            out.append(idx)
    return out


def get_layout(
    name: str | int,
    rotation_radius: float = ROTATION_RADIUS,
    translation_radius: float = TRANSLATION_RADIUS,
) -> DofLayout:
    """The layout called ``name``: ``"51"``, ``"39"`` or ``"28"`` (ints and ``"dof39"`` work too)."""
    key = str(name)
    key = LAYOUT_ALIASES.get(key, key)
    if key not in LAYOUT_TABLE:
        raise ValueError(
            f"unknown DOF layout {name!r}; expected one of {sorted(LAYOUT_TABLE)} "
            f"(or aliases {sorted(LAYOUT_ALIASES)})"
        )
    if not (rotation_radius > 0 and translation_radius > 0):
        raise ValueError("search radii must be positive")
    table = LAYOUT_TABLE[key]
    dofs = tuple((j, a) for j in JOINTS if j in table for a in table[j].split())
    index = np.array([full_index(j, a) for j, a in dofs], dtype=np.int64)
    radius = np.array([translation_radius if a[0] == "t" else rotation_radius for _, a in dofs])
    index.setflags(write=False)
    radius.setflags(write=False)
    return DofLayout(name=key, dofs=dofs, index=index, radius=radius)


def layout_names() -> list[str]:
    return sorted(LAYOUT_TABLE, key=int)
