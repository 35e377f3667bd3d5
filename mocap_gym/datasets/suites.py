"""The benchmark suites: the paper's nine sequences (3 subjects × 3 actions), synthesised.

HumanEva-I (the paper's data) needs a licence we cannot ship, so each suite rebuilds its nine
sequences, ``S1..S3 × walking, gesturing, boxing``, as synthetic recordings
(:func:`mocap_gym.datasets.recording.record`): our three recorded subjects (different build and
height, :data:`mocap_gym.body.mesh.SUBJECTS`), the default four-camera rig, the default lab
scene, masks from real background subtraction. Names are ``SUITE/SEQUENCE``, e.g.
``builtin-small/S1_walking``, ``cmu-full/S3_boxing``.

=========  ===============================================================================
suite      motion
=========  ===============================================================================
builtin    procedural walking (normative gait curves), gesturing and boxing
           (:func:`mocap_gym.datasets.motion.procedural_motion`), fixed seeds: identical
           ground truth on every machine, nothing to download
cmu        real CMU motion capture retargeted onto each subject: ``07_01.bvh`` (walk),
           ``111_37.bvh`` (wave), ``80_10.bvh`` (boxing) from a folder the user names
           (``motions_dir=`` or ``$MOCAP_GYM_MOTIONS``; our CI uses ``../shared/motions``),
           resampled to 60 fps, the T-pose frame dropped
=========  ===============================================================================

=========  ======  ========  =====  ======  ============================================
variant    frames  size      fps    images  use
=========  ======  ========  =====  ======  ============================================
small      10      320x240   60     png     tests, quick presets (whole suite < 1 min)
full       120     640x480   60     jpg     benchmarks (generated on demand, minutes)
=========  ======  ========  =====  ======  ============================================

The three subjects perform different stretches of each motion (S1 early, S2 in the middle, S3
late in the clip), as HumanEva's subjects perform their own trials. Walking paths are moved to
the capture area: the procedural walk follows a circle of radius 0.9 m; a CMU walk is centred on
the origin and turned so that it runs along the square's diagonal, and the full variant keeps
only as many frames as fit within ``|x|, |y| <= 1 m`` (fewer than 120 for a fast walker; the
number is in the metadata).

**Cache.** :func:`get_sequence` generates a sequence on first use into the cache folder
(``cache_dir``, else ``$MOCAP_GYM_CACHE``, else ``~/.cache/mocap_gym``) as
``SUITE/SEQUENCE-KEY/``, where ``KEY`` hashes everything that shapes the data (suite version,
recording version, variant, scene, sensor and segmentation parameters, the motion: for builtin
the ground-truth poses themselves, for cmu the BVH file's SHA-256), so any change regenerates
instead of serving stale data. Generation is safe under concurrency: a per-sequence file lock
(``fcntl``, where available) serialises generators, each writes to a private temporary folder
and publishes it with one atomic rename, so a reader sees a complete sequence or none.

Ground truth (poses, markers, initial pose = frame 0's ground truth) is numpy arithmetic on
fixed inputs: the same on every machine up to floating-point rounding of the platform's math
library. Images and masks go through the GL rasteriser (Mesa llvmpipe, a GPU driver) and may
differ in a few boundary pixels between machines. On one machine the masks have been identical
from run to run (serial or ``workers`` > 1: all 4,320 mask images of ``builtin-full``), while
the JPEG images of the full variant differed in about 2e-5 of their values, by at most 6 levels.
"""

from __future__ import annotations

import contextlib
import difflib
import functools
import hashlib
import json
import os
import shutil
import uuid
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mocap_gym.datasets.sequence import Sequence

__all__ = [
    "ACTIONS",
    "CMU_CLIPS",
    "SUBJECT_NAMES",
    "SUITE_VERSION",
    "VARIANTS",
    "Variant",
    "cache_root",
    "generate_suite",
    "get_sequence",
    "sequence_motion",
    "sequence_names",
    "split_name",
    "suite_names",
]

#: Bump when a suite definition changes its data (invalidates every cached sequence).
SUITE_VERSION = 1
SUBJECT_NAMES: tuple[str, ...] = ("S1", "S2", "S3")
ACTIONS: tuple[str, ...] = ("walking", "gesturing", "boxing")
#: The CMU clip of each action (files of ``../shared/motions``; see its README).
CMU_CLIPS: dict[str, str] = {
    "walking": "07_01.bvh",
    "gesturing": "111_37.bvh",
    "boxing": "80_10.bvh",
}
MOTION_SOURCES: tuple[str, ...] = ("builtin", "cmu")
#: Where in the available motion each subject's stretch starts (fraction of the slack).
_SUBJECT_START = {"S1": 0.15, "S2": 0.5, "S3": 0.85}
#: Procedural walking path radius (mm): root within 0.9 m, the body within about 1.2 m.
_WALK_RADIUS_MM = 900.0
#: Seconds of procedural motion each subject's stretch is chosen from.
_BUILTIN_SPAN_S = {"walking": 3.0, "gesturing": 4.0, "boxing": 2.4}
#: Half side of the square the CMU walk's root must stay in (mm).
_AREA_MM = 1000.0


@dataclass(frozen=True)
class Variant:
    """Size of a suite's sequences."""

    name: str
    n_frames: int
    width: int
    height: int
    fps: float = 60.0
    images: str | None = "png"
    background_frames: int = 12


VARIANTS: dict[str, Variant] = {
    "small": Variant("small", 10, 320, 240, images="png"),
    "full": Variant("full", 120, 640, 480, images="jpg"),
}


def suite_names() -> list[str]:
    """All suite names: ``builtin-small``, ``builtin-full``, ``cmu-small``, ``cmu-full``."""
    return [f"{m}-{v}" for m in MOTION_SOURCES for v in VARIANTS]


def sequence_names(suite: str) -> list[str]:
    """The nine full names ``SUITE/S{1,2,3}_{walking,gesturing,boxing}`` of a suite."""
    _parse_suite(suite)
    return [f"{suite}/{s}_{a}" for s in SUBJECT_NAMES for a in ACTIONS]


def _all_names() -> list[str]:
    return [n for s in suite_names() for n in sequence_names(s)]


def _parse_suite(suite: str) -> tuple[str, Variant]:
    if suite not in suite_names():
        close = difflib.get_close_matches(str(suite), suite_names(), n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
        raise ValueError(f"unknown suite {suite!r}; expected one of {suite_names()}{hint}")
    source, variant = suite.split("-", 1)
    return source, VARIANTS[variant]


def split_name(name: str) -> tuple[str, str, str, Variant]:
    """``"cmu-small/S2_boxing"`` → (motion source, subject, action, variant); ValueError if unknown."""
    if not isinstance(name, str) or name not in _all_names():
        close = difflib.get_close_matches(str(name), _all_names(), n=3, cutoff=0.6)
        hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
        raise ValueError(
            f"unknown sequence {name!r}; names are SUITE/SUBJECT_ACTION with SUITE in "
            f"{suite_names()}, SUBJECT in {list(SUBJECT_NAMES)}, ACTION in {list(ACTIONS)}{hint}"
        )
    suite, seq = name.split("/")
    source, variant = _parse_suite(suite)
    subject, action = seq.split("_", 1)
    return source, subject, action, variant


def cache_root(cache_dir: str | os.PathLike[str] | None = None) -> Path:
    """The cache folder: ``cache_dir``, else ``$MOCAP_GYM_CACHE``, else ``~/.cache/mocap_gym``."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("MOCAP_GYM_CACHE")
    if env:
        return Path(env)
    return Path.home() / ".cache" / "mocap_gym"


def _seed(name: str) -> int:
    """A fixed per-sequence seed (CRC-32 of the name without the variant: small and full of one
    sequence share their noise stream and motion variations)."""
    suite, seq = name.split("/")
    return zlib.crc32(f"{suite.split('-')[0]}/{seq}".encode())


# ----------------------------------------------------------------------------------- motion
def _motions_dir(motions_dir: str | os.PathLike[str] | None) -> Path:
    if motions_dir is None:
        env = os.environ.get("MOCAP_GYM_MOTIONS")
        if not env:
            raise ValueError(
                "the cmu suites are built from CMU BVH clips: pass motions_dir=FOLDER (or set "
                f"$MOCAP_GYM_MOTIONS) holding {', '.join(CMU_CLIPS.values())} (our CI uses "
                "../shared/motions)"
            )
        motions_dir = env
    return Path(motions_dir)


def _cmu_file(motions_dir: Path, action: str) -> Path:
    f = motions_dir / CMU_CLIPS[action]
    if not f.is_file():
        why = "folder does not exist" if not motions_dir.is_dir() else "file is missing"
        raise FileNotFoundError(
            f"{f}: the {action} clip of the cmu suites ({why}); the folder must hold "
            f"{', '.join(CMU_CLIPS.values())} (CMU BVH, cgspeed conversion; see "
            "../shared/motions/README.md)"
        )
    return f


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _window(n_avail: int, n: int, subject: str) -> slice:
    if n_avail < n:
        raise ValueError(f"the motion has {n_avail} frames, the sequence needs {n}")
    start = round(_SUBJECT_START[subject] * (n_avail - n))
    return slice(start, start + n)


def _place_walk(poses: np.ndarray, n: int, subject: str) -> tuple[np.ndarray, int]:
    """A CMU walk turned onto the capture square's diagonal, centred, and cut to fit it.

    Returns the poses (n' <= n frames) and n'."""
    from mocap_gym.body.skeleton import euler_zyx, matrix_to_euler_zyx

    p = poses.copy()
    d = p[-1, :2] - p[0, :2]
    yaw = np.pi / 4 - np.arctan2(d[1], d[0]) if np.linalg.norm(d) > 1 else 0.0
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    p[:, :3] = p[:, :3] @ rz.T
    p[:, 3:6] = matrix_to_euler_zyx(rz[None] @ euler_zyx(p[:, 3:6]))
    # the longest window (<= n frames) whose root stays within the square once centred
    n_fit = min(n, len(p))
    while n_fit > 1:
        w = p[_window(len(p), n_fit, subject)]
        lo, hi = w[:, :2].min(0), w[:, :2].max(0)
        if np.all(hi - lo <= 2 * _AREA_MM):
            break
        n_fit -= 1
    w = p[_window(len(p), n_fit, subject)].copy()
    lo, hi = w[:, :2].min(0), w[:, :2].max(0)
    w[:, :2] -= (lo + hi) / 2
    return w, n_fit


def sequence_motion(
    name: str, motions_dir: str | os.PathLike[str] | None = None
) -> tuple[np.ndarray, dict]:
    """The ground-truth poses (T, 51) of a suite sequence and a JSON-ready description.

    Pure numpy on fixed inputs (no GL): identical on every machine up to floating-point rounding.
    """
    from mocap_gym.body.mesh import load_body
    from mocap_gym.datasets.motion import load_motion, procedural_motion

    source, subject, action, variant = split_name(name)
    body = load_body(subject)
    n = variant.n_frames
    if source == "builtin":
        span = max(n, round(_BUILTIN_SPAN_S[action] * variant.fps))
        kw: dict[str, Any] = {"rng": np.random.default_rng(_seed(name))}
        if action == "walking":
            kw.update(radius_mm=_WALK_RADIUS_MM)
        motion = procedural_motion(action, body, span, variant.fps, **kw)
        window = _window(span, n, subject)
        poses = np.array(motion.poses[window])
        desc = {
            "source": motion.source,
            "params": {k: v for k, v in kw.items() if k != "rng"},
            "frames": [window.start, window.stop],
        }
        return poses, desc
    folder = _motions_dir(motions_dir)
    path = _cmu_file(folder, action)
    motion = load_motion(path, body, fps=variant.fps)
    if action == "walking":
        poses, n_fit = _place_walk(np.asarray(motion.poses), n, subject)
    else:
        window = _window(len(motion.poses), n, subject)
        poses = np.array(motion.poses[window])
        poses[:, :2] -= poses[:, :2].mean(0)  # centred on the origin
        n_fit = n
    desc = {
        "source": f"cmu:{path.name}",
        "sha256": _sha256(path),
        "resampled_fps": variant.fps,
        "n_frames": n_fit,
        "retarget": {
            k: v for k, v in motion.meta.items() if isinstance(v, (int, float, bool, str))
        },
    }
    return poses, desc


# ----------------------------------------------------------------------------------- cache
def _recording_params(variant: Variant) -> dict:
    from mocap_gym.datasets.formats.disk import VERSION
    from mocap_gym.datasets.synthetic.background import BackgroundModel
    from mocap_gym.datasets.synthetic.recording import RECORDING_VERSION, SensorModel

    bg = BackgroundModel()
    return {
        "suite_version": SUITE_VERSION,
        "recording_version": RECORDING_VERSION,
        "format_version": VERSION,
        "variant": asdict(variant),
        "sensor": asdict(SensorModel()),
        "background_model": {k: getattr(bg, k) for k in bg.__dataclass_fields__},
        "rig": "default",
    }


@functools.cache
def _scene_fingerprint() -> str:
    from mocap_gym.datasets.synthetic.scene import make_scene

    return make_scene(0).fingerprint()


def _key(name: str, poses: np.ndarray | None, desc: dict, variant: Variant) -> str:
    h = hashlib.sha256()
    h.update(name.encode())
    h.update(json.dumps(_recording_params(variant), sort_keys=True).encode())
    h.update(_scene_fingerprint().encode())
    h.update(json.dumps(desc, sort_keys=True, default=str).encode())
    if poses is not None:
        h.update(np.round(poses, 6).tobytes())
    return h.hexdigest()[:12]


def _cmu_desc_for_key(name: str, motions_dir: str | os.PathLike[str] | None) -> dict:
    """What identifies a cmu sequence without retargeting it (cheap): the clip's SHA-256."""
    _, _, action, _ = split_name(name)
    path = _cmu_file(_motions_dir(motions_dir), action)
    return {"source": f"cmu:{path.name}", "sha256": _sha256(path)}


@contextlib.contextmanager
def _file_lock(path: Path):
    """An exclusive advisory lock on ``path`` (fcntl); a no-op where fcntl is missing (the
    atomic rename in :func:`get_sequence` still keeps the cache consistent)."""
    try:
        import fcntl
    except ImportError:  # Windows: no advisory locks; duplicate work, never corruption
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _cached_path(name: str, cache_dir, motions_dir) -> tuple[Path, np.ndarray | None, dict | None]:
    source, _, _, variant = split_name(name)
    if source == "builtin":
        poses, desc = sequence_motion(name)
        key = _key(name, poses, desc, variant)
    else:
        poses, desc = None, None
        key = _key(name, None, _cmu_desc_for_key(name, motions_dir), variant)
    suite, seq = name.split("/")
    return cache_root(cache_dir) / suite / f"{seq}-{key}", poses, desc


def get_sequence(
    name: str,
    cache_dir: str | os.PathLike[str] | None = None,
    motions_dir: str | os.PathLike[str] | None = None,
    *,
    progress: bool = False,
    renderer: Any = None,
) -> Sequence:
    """The suite sequence ``name`` (e.g. ``"builtin-small/S1_walking"``), lazily read from the
    cache; generated there first if missing (see the module docstring).

    ``motions_dir``: the folder of CMU clips for ``cmu-*`` suites (else ``$MOCAP_GYM_MOTIONS``).
    ``renderer``: a :class:`~mocap_gym.datasets.scene.SceneRenderer` for the default rig at the
    variant's size and the default scene, to share across calls (:func:`generate_suite` does).
    Raises ValueError for an unknown name (with close matches) and FileNotFoundError for a
    missing motion file.
    """
    from mocap_gym.datasets.formats.disk import load_sequence

    final, poses, desc = _cached_path(name, cache_dir, motions_dir)
    if (final / "meta.json").is_file():
        return load_sequence(final)
    with _file_lock(final.with_name(final.name + ".lock")):
        if (final / "meta.json").is_file():  # another process made it while we waited
            return load_sequence(final)
        if poses is None:
            poses, desc = sequence_motion(name, motions_dir)
        tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")
        try:
            _record(name, poses, desc, tmp / "seq", progress=progress, renderer=renderer)
            try:
                os.rename(tmp / "seq", final)  # atomic; fails if another process published it
            except OSError:
                if not (final / "meta.json").is_file():
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        if not (final / "meta.json").is_file():
            raise ValueError(f"{final}: exists but is not a complete sequence; delete it")
    return load_sequence(final)


def _record(name, poses, desc, out: Path, *, progress: bool, renderer: Any) -> None:
    from mocap_gym.cameras.default import default_rig
    from mocap_gym.datasets.synthetic.recording import record
    from mocap_gym.datasets.synthetic.scene import make_scene

    _, subject, action, variant = split_name(name)
    rig = default_rig(variant.width, variant.height)
    scene = make_scene(0) if renderer is None else renderer.scene
    record(
        poses, subject, rig, scene, seed=_seed(name), out=out, fps=variant.fps, name=name,
        images=variant.images, background_frames=variant.background_frames, renderer=renderer,
        progress=progress,
        metadata={
            "suite": name.split("/")[0], "subject_name": subject, "action": action,
            "motion": desc, "suite_params": _recording_params(variant),
        },
    )  # fmt: skip


def _generate_one(name: str, cache_dir, motions_dir) -> str:
    """Worker of :func:`generate_suite`: generate one sequence into the cache (its own GL)."""
    return str(get_sequence(name, cache_dir, motions_dir).path)


def generate_suite(
    suite: str,
    cache_dir: str | os.PathLike[str] | None = None,
    motions_dir: str | os.PathLike[str] | None = None,
    *,
    progress: bool = False,
    workers: int = 1,
) -> list[Sequence]:
    """Generate (or find in the cache) all nine sequences of ``suite``; returns them in order.

    ``workers`` = 1: in this process, one GL scene renderer shared by the nine (the empty scene
    is rendered once). ``workers`` > 1: the missing sequences are generated by that many
    processes (``spawn``; each with its own GL context), safe with the cache's locks and atomic
    publication; masks and ground truth are the same as a serial generation's (images may
    differ in a few values, as between any two generations: see the module docstring).
    """
    from mocap_gym.cameras.default import default_rig
    from mocap_gym.datasets.synthetic.scene import SceneRenderer, make_scene

    if int(workers) < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    names = sequence_names(suite)
    _, variant = _parse_suite(suite)
    if suite.startswith("cmu"):
        for a in ACTIONS:  # fail before rendering anything
            _cmu_file(_motions_dir(motions_dir), a)
    todo = [
        n for n in names if not (_cached_path(n, cache_dir, motions_dir)[0] / "meta.json").is_file()
    ]
    from tqdm import tqdm

    if int(workers) > 1 and len(todo) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        n_proc = min(int(workers), len(todo))
        with ProcessPoolExecutor(n_proc, mp_context=mp.get_context("spawn")) as pool:
            futures = [pool.submit(_generate_one, n, cache_dir, motions_dir) for n in todo]
            bar = tqdm(total=len(futures), desc=f"suite {suite}", disable=not progress)
            for f in as_completed(futures):
                f.result()  # a failed generation raises here, naming its sequence
                bar.update()
            bar.close()
        todo = []
    renderer = None
    if todo:
        renderer = SceneRenderer(default_rig(variant.width, variant.height), make_scene(0))
    try:
        out = []
        for n in tqdm(names, desc=f"suite {suite}", disable=not progress or not todo):
            out.append(
                get_sequence(
                    n,
                    cache_dir,
                    motions_dir,
                    renderer=renderer,
                    progress=progress and variant.name == "full",  # per-frame bars: long runs
                )
            )
        return out
    finally:
        if renderer is not None:
            renderer.close()
