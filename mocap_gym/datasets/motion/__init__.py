"""Motion for the recordings: real motion capture (BVH, ASF/AMC) retargeted onto our 16-joint
skeleton, resampling, and procedural walking / gesturing / boxing as the no-data fallback.

Entry point: :func:`load_motion` (a file) and :func:`procedural_motion` (no file), both returning
a :class:`MotionSequence` of full poses (T, 51) in millimetres and radians::

    from mocap_gym.body.mesh import load_body
    from mocap_gym.datasets.motion import load_motion
    seq = load_motion("../shared/motions/07_01.bvh", load_body("model"), fps=60, layout="39")
    seq.poses.shape  # (158, 51)
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mocap_gym.body.layouts import get_layout
from mocap_gym.body.skeleton import check_full_poses
from mocap_gym.datasets.motion.asf_amc import read_asf_amc
from mocap_gym.datasets.motion.bvh import (
    is_skeleton_bvh,
    poses_from_skeleton_bvh,
    read_bvh,
    write_bvh,
)
from mocap_gym.datasets.motion.clip import SourceClip
from mocap_gym.datasets.motion.resample import resample_poses
from mocap_gym.datasets.motion.retarget import is_tpose, reduce_poses, retarget_clip


def _nice_fps(fps: float) -> float:
    """1/frame-time rounding: .0083333 s → 120.0 (files store the frame time to a few digits)."""
    r = round(fps)
    return float(r) if r > 0 and abs(fps - r) / fps < 1e-4 else float(fps)


@dataclass(frozen=True)
class MotionSequence:
    """A motion on our skeleton.

    Attributes:
        poses: (T, 51) float64, full poses (Tx, Ty, Tz mm, then rx, ry, rz rad per joint); DOF
            outside ``layout`` are 0.
        fps: frames per second.
        layout: the DOF layout the poses use (``"51"``, ``"39"`` or ``"28"``).
        source: where it came from (a path, or ``"procedural:walk"``…).
        meta: free-form details (retarget scale, despiked frames, parameters…).
    """

    poses: np.ndarray = field(repr=False)
    fps: float
    layout: str = "51"
    source: str = ""
    meta: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        p = check_full_poses(self.poses).copy()
        p.setflags(write=False)
        object.__setattr__(self, "poses", p)
        object.__setattr__(self, "layout", get_layout(self.layout).name)
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"fps must be positive, got {self.fps}")

    @property
    def n_frames(self) -> int:
        return int(self.poses.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.n_frames - 1) / self.fps

    def __len__(self) -> int:
        return self.n_frames

    def layout_vectors(self) -> np.ndarray:
        """(T, D) the poses in the layout's own coordinates."""
        return get_layout(self.layout).from_full(self.poses)

    def resampled(self, fps: float) -> MotionSequence:
        """This motion at ``fps`` (slerp; see :mod:`.resample`). Resample a 51-DOF sequence and
        then reduce it (:meth:`reduced`) for the best reduced motion."""
        poses = resample_poses(self.poses, self.fps, fps)
        if self.layout != "51":
            poses = get_layout(self.layout).project(poses)
        return MotionSequence(poses, float(fps), self.layout, self.source, dict(self.meta))

    def reduced(self, layout: str, body) -> MotionSequence:
        """This (51-DOF) motion re-solved for ``layout`` (:func:`~.retarget.reduce_poses`)."""
        if self.layout != "51" and get_layout(layout).name != self.layout:
            raise ValueError(f"reduce from the 51-DOF sequence, not from {self.layout!r}")
        poses = reduce_poses(self.poses, body, layout)
        return MotionSequence(poses, self.fps, layout, self.source, dict(self.meta))

    def slice(self, start: int = 0, stop: int | None = None, step: int = 1) -> MotionSequence:
        return MotionSequence(
            self.poses[start:stop:step], self.fps / step, self.layout, self.source, dict(self.meta)
        )


def load_clip(path: str | os.PathLike, asf: str | os.PathLike | None = None) -> SourceClip:
    """A BVH, or an AMC with its ASF (``asf``, else the sibling ``.asf`` of the same stem, else
    the only ``.asf`` in the folder), as a :class:`SourceClip`."""
    p = Path(path)
    ext = p.suffix.lower()
    if not p.is_file():
        raise FileNotFoundError(f"motion file {p} does not exist")
    if ext == ".bvh":
        return read_bvh(p).to_clip()
    if ext == ".amc":
        return read_asf_amc(_find_asf(p, asf), p)
    raise ValueError(f"{p}: unknown motion file type {ext!r}; expected .bvh or .amc (+ .asf)")


def _find_asf(amc: Path, asf: str | os.PathLike | None) -> Path:
    if asf is not None:
        return Path(asf)
    cand = amc.with_suffix(".asf")
    if cand.is_file():
        return cand
    stem = amc.stem.split("_")[0]  # CMU: 07_01.amc goes with 07.asf
    cand = amc.with_name(f"{stem}.asf")
    if cand.is_file():
        return cand
    found = sorted(amc.parent.glob("*.asf"))
    if len(found) == 1:
        return found[0]
    raise FileNotFoundError(
        f"{amc}: no skeleton file found (tried {amc.with_suffix('.asf').name}, {stem}.asf, "
        f"and a single .asf in the folder; found {[f.name for f in found]}); pass asf=PATH"
    )


def load_motion(
    path: str | os.PathLike,
    body,
    fps: float | None = None,
    layout: str = "51",
    *,
    asf: str | os.PathLike | None = None,
    drop_tpose: bool | None = None,
    max_speed: float | None = 40.0,
    center: bool = True,
) -> MotionSequence:
    """Read a motion file and put it on ``body`` (a :class:`~mocap_gym.body.mesh.BodyModel`).

    ``.bvh`` of our own 16-joint skeleton (as :func:`~.bvh.write_bvh` writes) is read as is;
    any other BVH or an ``.amc`` (+ ``.asf``) is taken as a CMU skeleton and retargeted
    (:mod:`.retarget`). ``fps``: resample to it (None keeps the file's). ``layout``: reduce to
    that DOF layout after resampling. ``drop_tpose``: drop frame 0 when it is the T-pose that the
    CMU BVH conversion prepends (None: when :func:`~.retarget.is_tpose` detects one).
    ``max_speed``/``center``: see :func:`~.retarget.retarget_clip`.
    """
    p = Path(path)
    meta: dict = {}
    if p.suffix.lower() == ".bvh" and p.is_file():
        bvh = read_bvh(p)
        if is_skeleton_bvh(bvh):
            full = poses_from_skeleton_bvh(bvh, body.skeleton)
            seq = MotionSequence(full, _nice_fps(bvh.fps), "51", str(p), {"retargeted": False})
            return _finish(seq, body, fps, layout)
        clip = bvh.to_clip()
    else:
        clip = load_clip(p, asf)
    if drop_tpose is None:
        drop_tpose = clip.n_frames > 1 and is_tpose(clip, 0) and not is_tpose(clip, 1)
    if drop_tpose:
        clip = clip.subset(slice(1, None))
    if clip.n_frames < 1:
        raise ValueError(f"{p}: no motion frames")
    res = retarget_clip(clip, body, "51", center=center, max_speed=max_speed)
    meta.update(
        retargeted=True,
        scale_mm_per_unit=res.scale,
        source_height_mm=res.source_height_mm,
        dropped_tpose=bool(drop_tpose),
        floor_tilt_deg=res.floor_tilt_deg,
    )
    seq = MotionSequence(res.full_poses, _nice_fps(clip.fps), "51", str(p), meta)
    return _finish(seq, body, fps, layout)


def _finish(seq: MotionSequence, body, fps: float | None, layout: str) -> MotionSequence:
    if fps is not None:
        seq = seq.resampled(fps)
    if get_layout(layout).name != "51":
        seq = seq.reduced(layout, body)
    return seq


from mocap_gym.datasets.motion.procedural import (  # noqa: E402
    GAIT_KEY_POINTS,
    procedural_motion,
)

__all__ = [
    "GAIT_KEY_POINTS",
    "MotionSequence",
    "is_tpose",
    "load_clip",
    "load_motion",
    "procedural_motion",
    "read_asf_amc",
    "read_bvh",
    "reduce_poses",
    "resample_poses",
    "retarget_clip",
    "write_bvh",
]
