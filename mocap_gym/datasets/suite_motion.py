"""Ground truth of the suite sequences: which motion, which window, placed where.

Pure numpy on fixed inputs (no GL): :func:`sequence_motion` gives a sequence's poses (T, 51),
mm / radians, identical on every machine up to floating-point rounding. How windows are chosen
and walks placed is described in :mod:`mocap_gym.datasets.suites` (*Windows*).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np

from mocap_gym.datasets.suite_names import (
    CMU_CLIPS,
    SUBJECT_NAMES,
    Family,
    SequenceName,
    parse_name,
)

__all__ = ["sequence_motion"]

#: Where in the available motion each subject's stretch starts (version 1: fraction of slack).
_SUBJECT_START = {"S1": 0.15, "S2": 0.5, "S3": 0.85}
#: Procedural walking path radius (mm): root within 0.9 m, the body within about 1.2 m.
_WALK_RADIUS_MM = 900.0
#: Seconds of procedural motion each subject's stretch is chosen from.
_BUILTIN_SPAN_S = {"walking": 3.0, "gesturing": 4.0, "boxing": 2.4}
#: Version-2 windows: a later subject's window has at least this share of the clip's best
#: window energy (else it may overlap earlier subjects' windows).
_MIN_SHARE = 0.8
#: Half side of the square the walk's root must stay in (mm).
_AREA_MM = 1000.0


def _motions_dir(motions_dir: str | os.PathLike[str] | None, family: Family | None = None) -> Path:
    if motions_dir is None:
        env = os.environ.get("MOCAP_GYM_MOTIONS")
        if not env:
            clips = CMU_CLIPS if family is None else family.clips
            raise ValueError(
                "the cmu suites are built from CMU BVH clips: pass motions_dir=FOLDER (or set "
                f"$MOCAP_GYM_MOTIONS) holding {', '.join(clips.values())} (our CI uses "
                "../shared/motions); the builtin suites ship the same motion"
            )
        motions_dir = env
    return Path(motions_dir)


def _cmu_file(motions_dir: Path, family: Family, action: str) -> Path:
    f = motions_dir / family.clips[action]
    if not f.is_file():
        why = "folder does not exist" if not motions_dir.is_dir() else "file is missing"
        raise FileNotFoundError(
            f"{f}: the {action} clip of the {family.name} suites ({why}); the folder must hold "
            f"{', '.join(family.clips.values())} (CMU BVH, cgspeed conversion; see "
            "../shared/motions/README.md)"
        )
    return f


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _fraction_window(n_avail: int, n: int, subject: str) -> slice:
    if n_avail < n:
        raise ValueError(f"the motion has {n_avail} frames, the sequence needs {n}")
    start = round(_SUBJECT_START[subject] * (n_avail - n))
    return slice(start, start + n)


def _to_diagonal(poses: np.ndarray) -> np.ndarray:
    """A walk turned about the vertical so that it runs along the capture square's diagonal."""
    from mocap_gym.body.skeleton import euler_zyx, matrix_to_euler_zyx

    p = poses.copy()
    d = p[-1, :2] - p[0, :2]
    yaw = np.pi / 4 - np.arctan2(d[1], d[0]) if np.linalg.norm(d) > 1 else 0.0
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    p[:, :3] = p[:, :3] @ rz.T
    p[:, 3:6] = matrix_to_euler_zyx(rz[None] @ euler_zyx(p[:, 3:6]))
    return p


def _centred(w: np.ndarray) -> np.ndarray:
    w = w.copy()
    lo, hi = w[:, :2].min(0), w[:, :2].max(0)
    w[:, :2] -= (lo + hi) / 2
    return w


def _fits(w: np.ndarray) -> bool:
    return bool(np.all(w[:, :2].max(0) - w[:, :2].min(0) <= 2 * _AREA_MM))


def _place_walk_v1(poses: np.ndarray, n: int, subject: str) -> tuple[np.ndarray, int]:
    """Version 1: a CMU walk on the diagonal, cut (from n frames down) to fit the square."""
    p = _to_diagonal(poses)
    n_fit = min(n, len(p))
    while n_fit > 1 and not _fits(p[_fraction_window(len(p), n_fit, subject)]):
        n_fit -= 1
    return _centred(p[_fraction_window(len(p), n_fit, subject)]), n_fit


def _energy_windows(name: SequenceName, motions: dict[str, np.ndarray]) -> dict[str, slice]:
    """Version 2: every subject's window of maximal motion energy (module docstring, *Windows*).

    ``motions``: every subject's clip of the action (full poses, mm / rad). Windows are chosen in
    the order S1, S2, S3, each from that subject's own energy, later ones away from earlier
    starts. The full variant's walk: the longest n whose three windows fit the capture square.
    """
    from mocap_gym.body.mesh import load_body
    from mocap_gym.datasets.motion.windows import motion_energy, next_window

    energy = {s: motion_energy(load_body(s).markers(m)) for s, m in motions.items()}
    T = min(len(m) for m in motions.values())
    n = name.variant.n_frames or T
    if n > T:
        raise ValueError(f"{name.canonical}: the motion has {T} frames, the sequence needs {n}")
    while True:
        chosen: list[int] = []
        for s in SUBJECT_NAMES:
            chosen.append(next_window(energy[s], n, chosen, min_share=_MIN_SHARE))
        out = {s: slice(c, c + n) for s, c in zip(SUBJECT_NAMES, chosen, strict=True)}
        walk = name.action == "walking" and name.family.motion != "procedural"
        if not walk or n <= 2 or all(_fits(_to_diagonal(motions[s][w])) for s, w in out.items()):
            return out
        if name.variant.n_frames is not None:
            raise ValueError(f"{name.canonical}: {n} frames of this walk leave the capture area")
        n -= 1


def _raw_motion(name: SequenceName, subject: str, motions_dir) -> tuple[np.ndarray, dict]:
    """The whole clip of ``name``'s action performed by ``subject`` (full poses) + description."""
    from mocap_gym.body.mesh import load_body

    fam, variant = name.family, name.variant
    if fam.motion == "asset":
        from mocap_gym.datasets.motion.cmu_asset import ASSET_VERSION, asset_meta, load_cmu_motion

        clip = fam.clips[name.action]
        poses = load_cmu_motion(subject, clip)
        return poses, {
            "source": f"cmu:{clip}",
            "sha256": asset_meta()["clips"][clip]["sha256"],
            "asset_version": ASSET_VERSION,
        }
    if fam.motion == "procedural":
        from mocap_gym.datasets.motion import procedural_motion

        sub = SequenceName(fam, variant, name.noise, subject, name.action)
        n = variant.n_frames or 0
        span = max(n, round(_BUILTIN_SPAN_S[name.action] * variant.fps))
        kw: dict[str, Any] = {"rng": np.random.default_rng(sub.seed)}
        if name.action == "walking":
            kw.update(radius_mm=_WALK_RADIUS_MM)
        motion = procedural_motion(name.action, load_body(subject), span, variant.fps, **kw)
        params = {k: v for k, v in kw.items() if k != "rng"}
        return np.array(motion.poses), {"source": motion.source, "params": params}
    from mocap_gym.datasets.motion import load_motion

    path = _cmu_file(_motions_dir(motions_dir, fam), fam, name.action)
    motion = load_motion(path, load_body(subject), fps=variant.fps)
    return np.asarray(motion.poses), {
        "source": f"cmu:{path.name}",
        "sha256": _sha256(path),
        "resampled_fps": variant.fps,
        "retarget": {
            k: v for k, v in motion.meta.items() if isinstance(v, (int, float, bool, str))
        },
    }


def sequence_motion(
    name: str, motions_dir: str | os.PathLike[str] | None = None
) -> tuple[np.ndarray, dict]:
    """The ground-truth poses (T, 51) of a suite sequence and a JSON-ready description.

    Pure numpy on fixed inputs (no GL): identical on every machine up to floating-point rounding.
    """
    n = parse_name(name)
    if n.family.windows == "fractions":
        return _motion_v1(n, motions_dir)
    if n.family.motion == "procedural":  # one subject's own motion: windows need every subject's
        motions = {s: _raw_motion(n, s, motions_dir)[0] for s in SUBJECT_NAMES}
        desc = _raw_motion(n, n.subject, motions_dir)[1]
    else:
        motions, descs = {}, {}
        for s in SUBJECT_NAMES:
            motions[s], descs[s] = _raw_motion(n, s, motions_dir)
        desc = descs[n.subject]
    window = _energy_windows(n, motions)[n.subject]
    poses = motions[n.subject][window]
    if n.family.hinges:
        from mocap_gym.body.mesh import load_body
        from mocap_gym.datasets.motion.retarget import hinge_poses

        poses = hinge_poses(poses, load_body(n.subject))
    if n.action == "walking" and n.family.motion != "procedural":
        poses = _to_diagonal(poses)
    if n.family.motion != "procedural":
        poses = _centred(poses)
    desc = {**desc, "frames": [window.start, window.stop], "window": "maximal motion energy"}
    if n.family.hinges:
        desc["joints"] = "elbows and knees as hinges"
    return np.ascontiguousarray(poses), desc


def _motion_v1(n: SequenceName, motions_dir) -> tuple[np.ndarray, dict]:
    """Version 1's motion, unchanged (fixed fractions of the clip)."""
    frames = n.variant.n_frames
    assert frames is not None  # version 1 variants have fixed lengths
    if n.family.motion == "procedural":
        poses, desc = _raw_motion(n, n.subject, motions_dir)
        window = _fraction_window(len(poses), frames, n.subject)
        return np.array(poses[window]), {**desc, "frames": [window.start, window.stop]}
    poses, desc = _raw_motion(n, n.subject, motions_dir)
    if n.action == "walking":
        poses, n_fit = _place_walk_v1(poses, frames, n.subject)
    else:
        poses = np.array(poses[_fraction_window(len(poses), frames, n.subject)])
        poses[:, :2] -= poses[:, :2].mean(0)  # centred on the origin
        n_fit = frames
    return poses, {**desc, "n_frames": n_fit}
