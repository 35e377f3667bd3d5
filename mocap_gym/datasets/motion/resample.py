"""Resampling pose sequences to another frame rate.

Translations are interpolated linearly; each joint's rotation by spherical linear interpolation
(:class:`scipy.spatial.transform.Slerp`) of its rotation matrix ``Rz·Ry·Rx`` (slerp commutes with
the joint frame ``C_j``, so interpolating in the joint frame or the world-aligned one is the
same), then turned back into ZYX Euler angles kept continuous with the input's first frame.

Resample 51-DOF poses, then reduce to a layout (:func:`~.retarget.reduce_poses`): slerp between
two 2-DOF rotations need not stay 2-DOF.
"""

from __future__ import annotations

import numpy as np

from mocap_gym.body.skeleton import N_JOINTS, check_full_poses, euler_zyx, matrix_to_euler_zyx
from mocap_gym.datasets.motion.rotations import continuous_euler


def resample_times(n_frames: int, fps_in: float, fps_out: float) -> np.ndarray:
    """Output sample times (s) covering the input's duration: 0, 1/fps_out, … ≤ (n-1)/fps_in."""
    if not (fps_in > 0 and fps_out > 0):
        raise ValueError(f"frame rates must be positive, got {fps_in} → {fps_out}")
    duration = (n_frames - 1) / fps_in
    n_out = int(np.floor(duration * fps_out + 1e-6)) + 1
    return np.arange(n_out) / fps_out


def resample_poses(full_poses: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """Full poses (T, 51) mm/rad sampled at ``fps_in`` → (T', 51) at ``fps_out``."""
    from scipy.spatial.transform import Rotation, Slerp

    poses = check_full_poses(full_poses)
    t = poses.shape[0]
    times = resample_times(t, fps_in, fps_out)
    if np.isclose(fps_in, fps_out):
        return poses.copy()
    src_t = np.arange(t) / fps_in
    if t == 1:
        return poses.copy()
    out = np.empty((len(times), poses.shape[1]))
    for k in range(3):
        out[:, k] = np.interp(times, src_t, poses[:, k])
    ang = poses[:, 3:].reshape(t, N_JOINTS, 3)
    mats = euler_zyx(ang)
    res = np.empty((len(times), N_JOINTS, 3))
    times = np.clip(times, 0.0, src_t[-1])
    for j in range(N_JOINTS):
        slerp = Slerp(src_t, Rotation.from_matrix(mats[:, j]))
        res[:, j] = matrix_to_euler_zyx(slerp(times).as_matrix())
    res = continuous_euler(np.concatenate([ang[:1], res], axis=0))[1:]
    out[:, 3:] = res.reshape(len(times), -1)
    return out
