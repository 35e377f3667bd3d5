"""The benchmark suites: the paper's nine sequences (3 subjects × 3 actions), synthesised.

HumanEva-I (the paper's data) needs a licence we cannot ship, so each suite rebuilds its nine
sequences, ``S1..S3 × walking, gesturing, boxing``, as synthetic recordings
(:func:`mocap_gym.datasets.synthetic.recording.record`): our three recorded subjects (different
build and height, :data:`mocap_gym.body.mesh.SUBJECTS`), the default four-camera rig, the default
lab scene, masks from background subtraction (or exact; see *Mask noise*).

**Names.** ``SUITE[@NOISE]/SEQUENCE`` with ``SUITE = FAMILY-VARIANT``, e.g.
``builtin-small/S1_walking``, ``builtin-small@exact/S1_walking``, ``cmu-full/S3_boxing``,
``builtin-v1-small/S2_gesturing``. A family name without a version (``builtin``, ``procedural``,
``cmu``) means its current version; a versioned name (``builtin-v1``) stays what it was, so that
earlier results can be regenerated.

=================  ========================================================================
family             motion
=================  ========================================================================
``builtin-v2``     real motion, shipped: the three CMU clips retargeted onto each subject
(``builtin``)      (:mod:`mocap_gym.datasets.motion.cmu_asset`; nothing to download): walk
                   ``07_01``, wave ``111_37``, boxing ``80_10``
``procedural-v2``  procedural walking (normative gait curves), gesturing and boxing
(``procedural``)   (:func:`mocap_gym.datasets.motion.procedural_motion`), fixed seeds
``cmu-v2``         the same CMU clips, read and retargeted from a folder the user names
(``cmu``)          (``motions_dir=`` or ``$MOCAP_GYM_MOTIONS``; our CI uses ``../shared/motions``)
``builtin-v1``     the first built-in suite, as it was: procedural motion, 10 / 120 frames,
                   ``bgsub-v1`` masks (what ``builtin`` meant before version 2)
``cmu-v1``         the first cmu suite, as it was (10 / 120 frames, ``bgsub-v1`` masks)
=================  ========================================================================

=========  ===========  ========  =====  ======  =============================================
variant    frames       size      fps    images  use
=========  ===========  ========  =====  ======  =============================================
small      60 (1 s)     192x144   60     jpg     the main job, tests, quick presets
full       whole clip   640x480   60     jpg     benchmarks (generated on demand, minutes)
v1 small   10           320x240   60     png     ``builtin-v1`` / ``cmu-v1`` only
v1 full    120          640x480   60     jpg     ``builtin-v1`` / ``cmu-v1`` only
=========  ===========  ========  =====  ======  =============================================

**Windows** (version 2). Each sequence is the stretch of its clip where the action happens: the
window of maximal joint motion energy (mean squared speed of the subject's 15 virtual joints,
root translation included), S1 first, then S2 and S3 each at least half a window away from the
starts already chosen where the clip allows (:mod:`mocap_gym.datasets.motion.windows`). The full
variant takes the whole clip (the walk: the longest stretch that fits the capture area). A walk
is turned to run along the capture square's diagonal and centred; its root stays within
``|x|, |y| <= 1 m``; the other actions are centred on the origin. Version 1 used fixed fractions
of the clip (S1 at 15 %, S2 at 50 %, S3 at 85 % of the slack).

**Mask noise.** ``@NOISE`` picks a level of :mod:`mocap_gym.datasets.synthetic.noise`: ``exact``,
``lab`` (the default of version 2), ``bgsub-v1`` (the default of version 1), ``harsh``. The
sensor noise and the motion are the same at every level; only the segmentation differs.

**Cache.** :func:`get_sequence` generates a sequence on first use into the cache folder
(``cache_dir``, else ``$MOCAP_GYM_CACHE``, else ``~/.cache/mocap_gym``) as
``SUITE[@NOISE]/SEQUENCE-KEY/`` (the family's versioned name), where ``KEY`` hashes everything
that shapes the data (the suite family and its version, recording version, variant, noise level,
scene, sensor and segmentation parameters, the motion: the ground-truth poses themselves, and for
cmu the BVH file's SHA-256), so any change regenerates instead of serving stale data. Generation
is safe under concurrency: a per-sequence file lock (``fcntl``, where available) serialises
generators, each writes to a private temporary folder and publishes it with one atomic rename,
so a reader sees a complete sequence or none.

Ground truth (poses, markers, initial pose = frame 0's ground truth) is numpy arithmetic on
fixed inputs: the same on every machine up to floating-point rounding of the platform's math
library. Images and masks go through the GL rasteriser (Mesa llvmpipe, a GPU driver) and may
differ in a few boundary pixels between machines. On one machine the masks have been identical
from run to run (serial or ``workers`` > 1: all 4,320 mask images of ``builtin-v1-full``), while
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
from mocap_gym.datasets.synthetic.noise import MaskNoise, get_noise, noise_names

__all__ = [
    "ACTIONS",
    "ALIASES",
    "CMU_CLIPS",
    "FAMILIES",
    "SUBJECT_NAMES",
    "SUITE_VERSION",
    "VARIANTS",
    "Family",
    "SequenceName",
    "Variant",
    "cache_root",
    "generate_suite",
    "get_sequence",
    "parse_name",
    "sequence_motion",
    "sequence_names",
    "split_name",
    "suite_names",
]

#: Bump when the suites' code changes every suite's data (invalidates every cached sequence);
#: a change of one family bumps that family's ``version`` into a new family instead.
SUITE_VERSION = 1
SUBJECT_NAMES: tuple[str, ...] = ("S1", "S2", "S3")
ACTIONS: tuple[str, ...] = ("walking", "gesturing", "boxing")
#: The CMU clip of each action (files of ``../shared/motions``; see its README).
CMU_CLIPS: dict[str, str] = {
    "walking": "07_01.bvh",
    "gesturing": "111_37.bvh",
    "boxing": "80_10.bvh",
}
#: Where in the available motion each subject's stretch starts (version 1: fraction of slack).
_SUBJECT_START = {"S1": 0.15, "S2": 0.5, "S3": 0.85}
#: Procedural walking path radius (mm): root within 0.9 m, the body within about 1.2 m.
_WALK_RADIUS_MM = 900.0
#: Seconds of procedural motion each subject's stretch is chosen from.
_BUILTIN_SPAN_S = {"walking": 3.0, "gesturing": 4.0, "boxing": 2.4}
#: Half side of the square the walk's root must stay in (mm).
_AREA_MM = 1000.0


@dataclass(frozen=True)
class Variant:
    """Size of a suite's sequences (``n_frames`` None: as long as the motion allows)."""

    name: str
    n_frames: int | None
    width: int
    height: int
    fps: float = 60.0
    images: str | None = "png"
    background_frames: int = 12


V1_VARIANTS: dict[str, Variant] = {
    "small": Variant("small", 10, 320, 240, images="png"),
    "full": Variant("full", 120, 640, 480, images="jpg"),
}
#: The current variants (version 2).
VARIANTS: dict[str, Variant] = {
    "small": Variant("small", 60, 192, 144, images="jpg"),
    "full": Variant("full", None, 640, 480, images="jpg"),
}


@dataclass(frozen=True)
class Family:
    """A versioned suite definition: where the motion comes from and how it is cut."""

    name: str  #: versioned name, e.g. "builtin-v2"
    base: str  #: the name without its version, e.g. "builtin"
    version: int
    motion: str  #: "asset" (shipped CMU), "procedural" or "cmu" (user's BVH folder)
    windows: str  #: "energy" (maximal motion energy) or "fractions" (version 1)
    default_noise: str
    variants: dict[str, Variant]
    #: Seeds derive from ``seed_name/SEQUENCE`` (version 1 keeps its original seeds).
    seed_name: str


FAMILIES: dict[str, Family] = {
    "builtin-v2": Family(
        "builtin-v2", "builtin", 2, "asset", "energy", "lab", VARIANTS, "builtin-v2"
    ),
    "procedural-v2": Family(
        "procedural-v2", "procedural", 2, "procedural", "energy", "lab", VARIANTS, "procedural-v2"
    ),
    "cmu-v2": Family("cmu-v2", "cmu", 2, "cmu", "energy", "lab", VARIANTS, "cmu-v2"),
    "builtin-v1": Family(
        "builtin-v1", "builtin", 1, "procedural", "fractions", "bgsub-v1", V1_VARIANTS, "builtin"
    ),
    "cmu-v1": Family("cmu-v1", "cmu", 1, "cmu", "fractions", "bgsub-v1", V1_VARIANTS, "cmu"),
}
#: Unversioned family names → their current version.
ALIASES: dict[str, str] = {"builtin": "builtin-v2", "procedural": "procedural-v2", "cmu": "cmu-v2"}


@dataclass(frozen=True)
class SequenceName:
    """A parsed ``SUITE[@NOISE]/SUBJECT_ACTION`` (:func:`parse_name`)."""

    family: Family
    variant: Variant
    noise: MaskNoise
    subject: str
    action: str

    @property
    def suite(self) -> str:
        """The canonical suite: versioned family, variant, and ``@noise`` unless the default."""
        at = "" if self.noise.name == self.family.default_noise else f"@{self.noise.name}"
        return f"{self.family.name}-{self.variant.name}{at}"

    @property
    def canonical(self) -> str:
        return f"{self.suite}/{self.subject}_{self.action}"

    @property
    def seed(self) -> int:
        """A fixed per-sequence seed (CRC-32 of the name without variant and noise: small and
        full of one sequence, and its noise levels, share their noise stream)."""
        return zlib.crc32(f"{self.family.seed_name}/{self.subject}_{self.action}".encode())


def suite_names() -> list[str]:
    """All suite names without a noise level: the current ones (``builtin-small``,
    ``builtin-full``, ``procedural-…``, ``cmu-…``), then the versioned ones (``builtin-v2-small``,
    …, ``builtin-v1-small``, ``cmu-v1-full``). Append ``@LEVEL`` for another mask noise."""
    out = [f"{a}-{v}" for a, fam in ALIASES.items() for v in FAMILIES[fam].variants]
    out += [f"{f}-{v}" for f, fam in FAMILIES.items() for v in fam.variants]
    return out


def _parse_suite(suite: str) -> tuple[Family, Variant, MaskNoise]:
    if not isinstance(suite, str):
        raise ValueError(f"a suite name is a string, got {suite!r}")
    base, at, noise = suite.partition("@")
    if base not in suite_names():
        close = difflib.get_close_matches(base, suite_names(), n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
        families = [*ALIASES, *FAMILIES]
        variants = sorted({v for f in FAMILIES.values() for v in f.variants}, reverse=True)
        raise ValueError(
            f"unknown suite {base!r}; expected one of {suite_names()}: FAMILY-VARIANT with "
            f"FAMILY in {families}, VARIANT in {variants}, optionally @NOISE with NOISE in "
            f"{noise_names()}{hint}"
        )
    fam_name, _, variant = base.rpartition("-")
    family = FAMILIES[ALIASES.get(fam_name, fam_name)]
    if at and not noise:
        raise ValueError(f"suite {suite!r}: '@' must be followed by a noise level {noise_names()}")
    return family, family.variants[variant], get_noise(noise if at else family.default_noise)


def sequence_names(suite: str) -> list[str]:
    """The nine full names ``SUITE/S{1,2,3}_{walking,gesturing,boxing}`` of a suite."""
    _parse_suite(suite)
    return [f"{suite}/{s}_{a}" for s in SUBJECT_NAMES for a in ACTIONS]


def parse_name(name: str) -> SequenceName:
    """``"builtin-small@exact/S2_boxing"`` → :class:`SequenceName`; ValueError (listing the valid
    suites, variants, noise levels, subjects and actions) if any part is unknown."""
    if not isinstance(name, str) or name.count("/") != 1:
        raise ValueError(
            f"unknown sequence {name!r}; names are SUITE[@NOISE]/SUBJECT_ACTION with SUITE in "
            f"{suite_names()}"
        )
    suite, seq = name.split("/")
    family, variant, noise = _parse_suite(suite)
    subject, _, action = seq.partition("_")
    if subject not in SUBJECT_NAMES or action not in ACTIONS:
        known = [f"{s}_{a}" for s in SUBJECT_NAMES for a in ACTIONS]
        close = difflib.get_close_matches(seq, known, n=3, cutoff=0.6)
        hint = f"; did you mean {', '.join(repr(f'{suite}/{c}') for c in close)}?" if close else ""
        raise ValueError(
            f"unknown sequence {name!r}; names are SUITE/SUBJECT_ACTION with SUBJECT in "
            f"{list(SUBJECT_NAMES)}, ACTION in {list(ACTIONS)}{hint}"
        )
    return SequenceName(family, variant, noise, subject, action)


def split_name(name: str) -> tuple[str, str, str, Variant]:
    """``"cmu-small/S2_boxing"`` → (family without version, subject, action, variant)."""
    n = parse_name(name)
    return n.family.base, n.subject, n.action, n.variant


def cache_root(cache_dir: str | os.PathLike[str] | None = None) -> Path:
    """The cache folder: ``cache_dir``, else ``$MOCAP_GYM_CACHE``, else ``~/.cache/mocap_gym``."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("MOCAP_GYM_CACHE")
    if env:
        return Path(env)
    return Path.home() / ".cache" / "mocap_gym"


# ----------------------------------------------------------------------------------- motion
def _motions_dir(motions_dir: str | os.PathLike[str] | None) -> Path:
    if motions_dir is None:
        env = os.environ.get("MOCAP_GYM_MOTIONS")
        if not env:
            raise ValueError(
                "the cmu suites are built from CMU BVH clips: pass motions_dir=FOLDER (or set "
                f"$MOCAP_GYM_MOTIONS) holding {', '.join(CMU_CLIPS.values())} (our CI uses "
                "../shared/motions); the builtin suites ship the same motion"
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
            chosen.append(next_window(energy[s], n, chosen))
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

        poses = load_cmu_motion(subject, name.action)
        clip = asset_meta()["clips"][name.action]
        return poses, {
            "source": f"cmu:{clip['file']}",
            "sha256": clip["sha256"],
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

    path = _cmu_file(_motions_dir(motions_dir), name.action)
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
    if n.action == "walking" and n.family.motion != "procedural":
        poses = _to_diagonal(poses)
    if n.family.motion != "procedural":
        poses = _centred(poses)
    desc = {**desc, "frames": [window.start, window.stop], "window": "maximal motion energy"}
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


# ----------------------------------------------------------------------------------- cache
def _recording_params(n: SequenceName) -> dict:
    from mocap_gym.datasets.formats.disk import VERSION
    from mocap_gym.datasets.synthetic.recording import RECORDING_VERSION

    return {
        "suite_version": SUITE_VERSION,
        "family": n.family.name,
        "family_version": n.family.version,
        "recording_version": RECORDING_VERSION,
        "format_version": VERSION,
        "variant": asdict(n.variant),
        "noise": n.noise.params(),
        "rig": "default",
    }


@functools.cache
def _scene_fingerprint() -> str:
    from mocap_gym.datasets.synthetic.scene import make_scene

    return make_scene(0).fingerprint()


def _key(n: SequenceName, poses: np.ndarray | None, desc: dict) -> str:
    h = hashlib.sha256()
    h.update(n.canonical.encode())
    h.update(json.dumps(_recording_params(n), sort_keys=True).encode())
    h.update(_scene_fingerprint().encode())
    h.update(json.dumps(desc, sort_keys=True, default=str).encode())
    if poses is not None:
        h.update(np.round(poses, 6).tobytes())
    return h.hexdigest()[:12]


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
    n = parse_name(name)
    if n.family.motion == "cmu":  # what identifies it without retargeting (cheap): the SHA-256
        path = _cmu_file(_motions_dir(motions_dir), n.action)
        poses, desc = None, None
        key = _key(n, None, {"source": f"cmu:{path.name}", "sha256": _sha256(path)})
    else:
        poses, desc = sequence_motion(name)
        key = _key(n, poses, desc)
    return cache_root(cache_dir) / n.suite / f"{n.subject}_{n.action}-{key}", poses, desc


def get_sequence(
    name: str,
    cache_dir: str | os.PathLike[str] | None = None,
    motions_dir: str | os.PathLike[str] | None = None,
    *,
    progress: bool = False,
    renderer: Any = None,
) -> Sequence:
    """The suite sequence ``name`` (e.g. ``"builtin-small/S1_walking"``,
    ``"builtin-small@exact/S1_walking"``), lazily read from the cache; generated there first if
    missing (see the module docstring).

    ``motions_dir``: the folder of CMU clips for ``cmu-*`` suites (else ``$MOCAP_GYM_MOTIONS``).
    ``renderer``: a :class:`~mocap_gym.rendering.scene_gl.SceneRenderer` for the default
    rig at the variant's size and the default scene, to share across calls
    (:func:`generate_suite` does). Raises ValueError for an unknown suite, variant, noise level
    or sequence (listing the valid ones) and FileNotFoundError for a missing motion file.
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

    n = parse_name(name)
    v = n.variant
    rig = default_rig(v.width, v.height)
    scene = make_scene(0) if renderer is None else renderer.scene
    record(
        poses, n.subject, rig, scene, seed=n.seed, out=out, fps=v.fps, name=n.canonical,
        images=v.images, background_frames=v.background_frames, renderer=renderer,
        progress=progress, ideal_masks=n.noise.ideal, sensor=n.noise.sensor,
        background=n.noise.background_model(),
        metadata={
            "suite": n.suite, "family": n.family.name, "noise": n.noise.name,
            "subject_name": n.subject, "action": n.action, "motion": desc,
            "suite_params": _recording_params(n),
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
    from mocap_gym.datasets.synthetic.scene import make_scene
    from mocap_gym.rendering.scene_gl import SceneRenderer

    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    names = sequence_names(suite)
    family, variant, _ = _parse_suite(suite)
    if family.motion == "cmu":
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
