"""The 16-joint skeleton and batched forward kinematics.

Conventions (used everywhere in mocap_gym):

* Units: millimetres and radians.
* World frame: Z up. The rest pose stands at the origin facing **-Y**; its left side is **+X**.
* Joints (paper Fig. 1b), a tree rooted at ``Root`` (the pelvis)::

      Root -> BottomSpine -> UpperSpine -> {Neck, LShoulder -> LElbow -> LWrist,
                                                  RShoulder -> RElbow -> RWrist}
      Root -> {LHip -> LKnee -> LAnkle, RHip -> RKnee -> RAnkle}

  Joint ``j`` rotates the body segment below it (its *part*): ``LShoulder`` moves the upper arm,
  ``LElbow`` the forearm, ``LWrist`` the hand, ``Neck`` the head and neck, and so on.
* A pose is the root translation ``(Tx, Ty, Tz)`` (world position of the Root joint, mm) plus
  three rotation angles ``(rx, ry, rz)`` per joint. Joint ``j``'s local rotation is
  ``C_j · Rz(rz) · Ry(ry) · Rx(rx) · C_jᵀ`` (the Euler order of the CMU BVH files), where ``C_j``
  is the joint's rest frame (columns = its local x, y, z axes in world coordinates). All rest frames
  are the world axes except the elbows and wrists, whose frames follow the arm:

  - elbow: ``y`` is the flexion axis (normal of the plane through shoulder, elbow and wrist,
    oriented so that a positive ``ry`` flexes the elbow), ``x`` along the upper arm;
  - wrist: ``x`` along the forearm, ``y`` the flexion axis (as the elbow's), ``z = x × y`` the
    radial/ulnar deviation axis.

  With world-aligned frames: ``rx`` about the lateral axis (+X, to the body's left; a positive
  knee ``rx`` flexes the knee, a positive hip ``rx`` swings the leg backwards), ``ry`` about the
  back-to-front axis (+Y points backwards), ``rz`` about the vertical (+Z, positive turns left).
* All zero angles is the rest pose of the MakeHuman hm08 mesh (arms down about 50°, elbows
  slightly bent, hands in front of the hips); see :mod:`mocap_gym.body.mesh`.

Forward kinematics is batched: N poses at once, a loop over the 16 joints only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

JOINTS: tuple[str, ...] = (
    "Root",
    "BottomSpine",
    "UpperSpine",
    "Neck",
    "LShoulder",
    "LElbow",
    "LWrist",
    "RShoulder",
    "RElbow",
    "RWrist",
    "LHip",
    "LKnee",
    "LAnkle",
    "RHip",
    "RKnee",
    "RAnkle",
)
PARENT_NAMES: dict[str, str | None] = {
    "Root": None,
    "BottomSpine": "Root",
    "UpperSpine": "BottomSpine",
    "Neck": "UpperSpine",
    "LShoulder": "UpperSpine",
    "LElbow": "LShoulder",
    "LWrist": "LElbow",
    "RShoulder": "UpperSpine",
    "RElbow": "RShoulder",
    "RWrist": "RElbow",
    "LHip": "Root",
    "LKnee": "LHip",
    "LAnkle": "LKnee",
    "RHip": "Root",
    "RKnee": "RHip",
    "RAnkle": "RKnee",
}
N_JOINTS = len(JOINTS)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINTS)}
PARENTS: np.ndarray = np.array(
    [-1 if PARENT_NAMES[n] is None else JOINT_INDEX[PARENT_NAMES[n]] for n in JOINTS],
    dtype=np.int64,
)
PARENTS.setflags(write=False)

#: The 15 HumanEva-I virtual joints (the evaluation of eq. 20), in this order everywhere.
MARKERS: tuple[str, ...] = (
    "pelvis",
    "thorax",
    "head",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
    "l_hip",
    "l_knee",
    "l_ankle",
    "r_hip",
    "r_knee",
    "r_ankle",
)

#: Joints whose rest frame follows the arm instead of the world axes.
_ARM_CHAINS = (("LShoulder", "LElbow", "LWrist"), ("RShoulder", "RElbow", "RWrist"))


def euler_zyx(angles: np.ndarray) -> np.ndarray:
    """Rotation matrices ``Rz(rz) @ Ry(ry) @ Rx(rx)``.

    angles: (..., 3) float, radians, as (rx, ry, rz). Returns (..., 3, 3).
    """
    angles = np.asarray(angles, dtype=np.float64)
    cx, cy, cz = np.cos(angles[..., 0]), np.cos(angles[..., 1]), np.cos(angles[..., 2])
    sx, sy, sz = np.sin(angles[..., 0]), np.sin(angles[..., 1]), np.sin(angles[..., 2])
    out = np.empty((*angles.shape[:-1], 3, 3))
    out[..., 0, 0] = cz * cy
    out[..., 0, 1] = cz * sy * sx - sz * cx
    out[..., 0, 2] = cz * sy * cx + sz * sx
    out[..., 1, 0] = sz * cy
    out[..., 1, 1] = sz * sy * sx + cz * cx
    out[..., 1, 2] = sz * sy * cx - cz * sx
    out[..., 2, 0] = -sy
    out[..., 2, 1] = cy * sx
    out[..., 2, 2] = cy * cx
    return out


def matrix_to_euler_zyx(rot: np.ndarray) -> np.ndarray:
    """Inverse of :func:`euler_zyx`: (..., 3, 3) rotation matrices → (..., 3) (rx, ry, rz).

    ``ry`` is in [-π/2, π/2]; at the gimbal lock (|ry| = π/2) ``rx`` is set to 0.
    """
    rot = np.asarray(rot, dtype=np.float64)
    sy = np.clip(-rot[..., 2, 0], -1.0, 1.0)
    ry = np.arcsin(sy)
    cy = np.sqrt(np.maximum(0.0, 1.0 - sy * sy))
    locked = cy < 1e-9
    rx = np.where(locked, 0.0, np.arctan2(rot[..., 2, 1], rot[..., 2, 2]))
    rz = np.where(
        locked,
        np.arctan2(-rot[..., 0, 1], rot[..., 1, 1]),
        np.arctan2(rot[..., 1, 0], rot[..., 0, 0]),
    )
    return np.stack([rx, ry, rz], axis=-1)


def _normalise(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    if n < 1e-9:
        raise ValueError(f"degenerate skeleton geometry: zero-length vector {v}")
    return v / n


def rest_frames(rest_joints: np.ndarray) -> np.ndarray:
    """Rest frames ``C_j`` (16, 3, 3) for joint positions ``rest_joints`` (16, 3) mm.

    Identity for every joint but the elbows and wrists (see the module docstring).
    """
    frames = np.repeat(np.eye(3)[None], N_JOINTS, axis=0)
    forward = np.array([0.0, -1.0, 0.0])
    for shoulder, elbow, wrist in _ARM_CHAINS:
        s, e, w = (rest_joints[JOINT_INDEX[n]] for n in (shoulder, elbow, wrist))
        upper, fore = _normalise(e - s), _normalise(w - e)
        axis = np.cross(upper, fore)
        if np.linalg.norm(axis) < 1e-3:  # straight arm: flex towards the front
            axis = np.cross(upper, forward)
        axis = _normalise(axis)
        # Elbow: x along the upper arm, y the flexion axis.
        x = _normalise(upper - axis * (upper @ axis))
        frames[JOINT_INDEX[elbow]] = np.stack([x, axis, np.cross(x, axis)], axis=1)
        # Wrist: x along the forearm, y the flexion axis.
        x = _normalise(fore - axis * (fore @ axis))
        frames[JOINT_INDEX[wrist]] = np.stack([x, axis, np.cross(x, axis)], axis=1)
    return frames


@dataclass(frozen=True)
class Skeleton:
    """A skeleton's rest geometry: joint positions (mm, world frame, rest pose) and rest frames.

    Build it from a body model (:meth:`mocap_gym.body.mesh.BodyModel.skeleton`) or from joint
    positions with :meth:`from_rest_joints`.
    """

    rest_joints: np.ndarray  # (16, 3) float64, mm
    frames: np.ndarray = field(repr=False)  # (16, 3, 3) float64

    def __post_init__(self) -> None:
        rj = np.asarray(self.rest_joints, dtype=np.float64)
        if rj.shape != (N_JOINTS, 3) or not np.all(np.isfinite(rj)):
            raise ValueError(
                f"rest_joints must be a finite ({N_JOINTS}, 3) array in mm, got shape {rj.shape}"
            )
        fr = np.asarray(self.frames, dtype=np.float64)
        if fr.shape != (N_JOINTS, 3, 3):
            raise ValueError(f"frames must be ({N_JOINTS}, 3, 3), got {fr.shape}")
        rj.setflags(write=False)
        fr.setflags(write=False)
        object.__setattr__(self, "rest_joints", rj)
        object.__setattr__(self, "frames", fr)

    @classmethod
    def from_rest_joints(cls, rest_joints: np.ndarray) -> Skeleton:
        rj = np.asarray(rest_joints, dtype=np.float64)
        if rj.shape != (N_JOINTS, 3):
            raise ValueError(f"rest_joints must be ({N_JOINTS}, 3) mm, got shape {rj.shape}")
        return cls(rest_joints=rj, frames=rest_frames(rj))

    @property
    def offsets(self) -> np.ndarray:
        """(16, 3) mm: each joint's rest position relative to its parent (the Root's is absolute)."""
        off = self.rest_joints.copy()
        off[1:] -= self.rest_joints[PARENTS[1:]]
        return off

    def local_rotations(self, angles: np.ndarray) -> np.ndarray:
        """Per-joint local rotations in world-aligned rest coordinates.

        angles: (N, 16, 3) radians (rx, ry, rz) → (N, 16, 3, 3) = C · Rzyx · Cᵀ.
        """
        m = euler_zyx(angles)
        return np.einsum("jab,njbc,jdc->njad", self.frames, m, self.frames, optimize=True)

    def forward(self, full_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Batched forward kinematics.

        full_poses: (N, 51) float, the full pose (Tx, Ty, Tz in mm, then rx, ry, rz per joint in
        :data:`JOINTS` order, radians); see :mod:`mocap_gym.body.layouts` for the reduced layouts.

        Returns ``(rotations, positions)``: (N, 16, 3, 3) global rotation of every joint's part
        relative to the rest pose, and (N, 16, 3) world joint positions in mm. A point ``x`` of
        part ``j`` in the rest pose moves to ``rotations[:, j] @ (x - rest_joints[j]) +
        positions[:, j]``.
        """
        poses = check_full_poses(full_poses)
        n = poses.shape[0]
        local = self.local_rotations(poses[:, 3:].reshape(n, N_JOINTS, 3))
        rot = np.empty_like(local)
        pos = np.empty((n, N_JOINTS, 3))
        rot[:, 0] = local[:, 0]
        pos[:, 0] = poses[:, :3]
        offsets = self.offsets
        for j in range(1, N_JOINTS):
            p = PARENTS[j]
            rot[:, j] = rot[:, p] @ local[:, j]
            pos[:, j] = pos[:, p] + rot[:, p] @ offsets[j]
        return rot, pos

    def rest_pose(self) -> np.ndarray:
        """The (51,) full pose of the rest posture: Root at its rest position, all angles zero."""
        pose = np.zeros(3 + 3 * N_JOINTS)
        pose[:3] = self.rest_joints[0]
        return pose


def check_full_poses(full_poses: np.ndarray) -> np.ndarray:
    """Validate (N, 51) or (51,) full poses; returns a float64 (N, 51) array."""
    poses = np.asarray(full_poses, dtype=np.float64)
    if poses.ndim == 1:
        poses = poses[None]
    if poses.ndim != 2 or poses.shape[1] != 3 + 3 * N_JOINTS:
        raise ValueError(
            f"full poses must have shape (N, {3 + 3 * N_JOINTS}) (Tx, Ty, Tz mm + 3 angles per "
            f"joint), got {np.shape(full_poses)}"
        )
    if not np.all(np.isfinite(poses)):
        bad = np.argwhere(~np.isfinite(poses))[0]
        raise ValueError(
            f"poses must be finite; row {bad[0]} column {bad[1]} is {poses[tuple(bad)]}"
        )
    return poses
