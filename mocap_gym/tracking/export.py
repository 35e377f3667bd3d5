"""Export a tracked motion: CSV of joint and marker positions, and BVH of the joint angles."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mocap_gym.body.mesh import BodyModel
from mocap_gym.body.skeleton import JOINTS, MARKERS


def joint_positions_table(body: BodyModel, poses: np.ndarray, frames: np.ndarray | None = None):
    """A DataFrame, one row per frame: ``frame``, then ``<joint>_x/_y/_z`` for the 16 joints and
    ``<marker>_x/_y/_z`` for the 15 HumanEva virtual joints, in mm (world frame, Z up)."""
    import pandas as pd

    poses = np.asarray(poses, dtype=np.float64)
    _, pos = body.forward(poses)
    markers = body.markers(poses)
    cols: dict[str, np.ndarray] = {
        "frame": np.arange(len(poses)) if frames is None else np.asarray(frames)
    }
    for names, arr in ((JOINTS, pos), (MARKERS, markers)):
        for i, name in enumerate(names):
            for a, axis in enumerate("xyz"):
                cols[f"{name}_{axis}"] = arr[:, i, a]
    return pd.DataFrame(cols)


def export_csv(path: str | Path, body: BodyModel, poses: np.ndarray, frames=None) -> Path:
    """Write :func:`joint_positions_table` to ``path`` (CSV, mm)."""
    path = Path(path)
    joint_positions_table(body, poses, frames).to_csv(path, index=False, float_format="%.3f")
    return path


def export_bvh(path: str | Path, body: BodyModel, poses: np.ndarray, fps: float) -> Path:
    """Write the tracked joint angles as BVH (our 16-joint skeleton, ZYX channels, mm)."""
    from mocap_gym.datasets.motion.bvh import write_bvh

    path = Path(path)
    write_bvh(path, np.asarray(poses, dtype=np.float64), body.skeleton, fps)
    return path
