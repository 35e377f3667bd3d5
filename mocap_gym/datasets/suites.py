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
``builtin-v4``     real motion, shipped: CMU clips retargeted onto each subject
(``builtin``)      (:mod:`mocap_gym.datasets.motion.cmu_asset`; nothing to download): walk
                   ``07_01``, waving ``143_25`` (both arms), boxing ``80_10``; elbows and
                   knees re-solved as the model's hinges (*Joints* below); small variant at
                   320x240
``procedural-v2``  procedural walking (normative gait curves), gesturing and boxing
(``procedural``)   (:func:`mocap_gym.datasets.motion.procedural_motion`), fixed seeds
``cmu-v4``         the same CMU clips, read and retargeted from a folder the user names
(``cmu``)          (``motions_dir=`` or ``$MOCAP_GYM_MOTIONS``; our CI uses ``../shared/motions``)
``builtin-v3``     version 3, as it was: version 4 with gesturing from the one-hand wave
                   ``111_37`` (what ``builtin`` meant before version 4)
``cmu-v3``         the cmu suite of version 3, as it was
``builtin-v2``     version 2, as it was: the CMU clips with three-axis elbows and knees,
                   small variant at 192x144 (what ``builtin`` meant before version 3)
``cmu-v2``         the cmu suite of version 2, as it was
``builtin-v1``     the first built-in suite, as it was: procedural motion, 10 / 120 frames,
                   ``bgsub-v1`` masks (what ``builtin`` meant before version 2)
``cmu-v1``         the first cmu suite, as it was (10 / 120 frames, ``bgsub-v1`` masks)
=================  ========================================================================

=========  ===========  ========  =====  ======  =============================================
variant    frames       size      fps    images  use
=========  ===========  ========  =====  ======  =============================================
small      60 (1 s)     320x240   60     jpg     the main job, tests, quick presets (versions 3, 4)
full       whole clip   640x480   60     jpg     benchmarks (generated on demand, minutes)
v2 small   60 (1 s)     192x144   60     jpg     ``builtin-v2`` / ``procedural-v2`` / ``cmu-v2``
v1 small   10           320x240   60     png     ``builtin-v1`` / ``cmu-v1`` only
v1 full    120          640x480   60     jpg     ``builtin-v1`` / ``cmu-v1`` only
=========  ===========  ========  =====  ======  =============================================

The small variants draw the recorded subject with an 8,000-triangle decimated copy of its mesh
(``Variant.subject_faces``; :mod:`~mocap_gym.datasets.synthetic.subject_mesh`), for about half
the GL time; the other variants draw the full mesh. Version 3's small variant is 320x240, not
192x144, so that a hand against the hip stays wider than a lab segmentation's boundary errors
(the measurements: ``docs/format.md``, *Suite history*).

**Joints** (version 3). A CMU elbow or knee has three rotation channels, the model's is a hinge
(Table 1: elbow ``ry``, knee ``rx`` in every layout). Version 2 kept the three channels, so its
true poses were partly out of the 39-DOF model's reach whatever the search. Version 3 re-solves
every frame with the shoulder (hip) taking the twist that lets the hinge point the forearm
(shin) along its bone, the hinge the flexion, and the wrist (ankle) the hand's (foot's) rotation
(:func:`~mocap_gym.datasets.motion.retarget.hinge_poses`), keeping the 15 joints of eq. 20 where
they were up to the limb's straightness, so that the 39-DOF model reaches the true pose
(``docs/format.md``, *Suite history*, for how far).

**Gesturing** (version 4). Versions 2 and 3 gestured with CMU 111_37, a wave of one raised
hand, too little motion for holding the start pose still to be far off under the ``lab``
masks; version 4 takes CMU 143_25, whose arms move far more, with the same windows rule
(``docs/format.md``, *Suite history*).

**Windows** (versions 2, 3 and 4). Each sequence is the stretch of its clip where the action
happens: the window of maximal joint motion energy (mean squared speed of the subject's 15
virtual joints, root translation included), S1 first, then S2 and S3 each at least half a
window away from the starts already chosen where the clip has another window with 80 % of the
best one's energy, and closer (down to the same window) where it has not
(:mod:`mocap_gym.datasets.motion.windows`). The full variant takes the whole clip (the walk: the
longest stretch that fits the capture area). A walk is turned to run along the capture square's
diagonal and centred; its root stays within ``|x|, |y| <= 1 m``; the other actions are centred
on the origin. Version 1 used fixed fractions of the clip (S1 at 15 %, S2 at 50 %, S3 at 85 % of
the slack).

**Mask noise.** ``@NOISE`` picks a level of :mod:`mocap_gym.datasets.synthetic.noise`: ``exact``,
``lab`` (the default of versions 2 and 3), ``bgsub-v1`` (the default of version 1), ``harsh``. The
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
differ in a few boundary pixels between machines (``docs/format.md``, *Suite history*).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import shutil
import uuid
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from mocap_gym.datasets.sequence import Sequence
from mocap_gym.datasets.suite_motion import _cmu_file, _motions_dir, _sha256, sequence_motion
from mocap_gym.datasets.suite_names import (
    ACTIONS,
    ALIASES,
    CMU_CLIPS,
    FAMILIES,
    SUBJECT_NAMES,
    V1_VARIANTS,
    V3_CMU_CLIPS,
    VARIANTS,
    Family,
    SequenceName,
    Variant,
    _parse_suite,
    parse_name,
    sequence_names,
    split_name,
    suite_names,
)

__all__ = [
    "ACTIONS",
    "ALIASES",
    "CMU_CLIPS",
    "FAMILIES",
    "SUBJECT_NAMES",
    "SUITE_VERSION",
    "V1_VARIANTS",
    "V3_CMU_CLIPS",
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


def cache_root(cache_dir: str | os.PathLike[str] | None = None) -> Path:
    """The cache folder: ``cache_dir``, else ``$MOCAP_GYM_CACHE``, else ``~/.cache/mocap_gym``."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("MOCAP_GYM_CACHE")
    if env:
        return Path(env)
    return Path.home() / ".cache" / "mocap_gym"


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
        # a field left at its default is not named, so adding one keeps the older suites' keys
        "variant": {k: v for k, v in asdict(n.variant).items() if k != "subject_faces" or v},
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
    if poses is not None:  # + 0.0: -0.0 (a value within rounding of zero) hashes as 0.0
        h.update((np.round(poses, 6) + 0.0).tobytes())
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
        path = _cmu_file(_motions_dir(motions_dir, n.family), n.family, n.action)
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
    missing (see the module docstring). Its ``name`` is ``name`` as given; ``meta.json`` holds
    the versioned one (``builtin-v2-small/S1_walking``).

    ``motions_dir``: the folder of CMU clips for ``cmu-*`` suites (else ``$MOCAP_GYM_MOTIONS``).
    ``renderer``: a :class:`~mocap_gym.rendering.scene_gl.SceneRenderer` for the default
    rig at the variant's size and the default scene, to share across calls
    (:func:`generate_suite` does). Raises ValueError for an unknown suite, variant, noise level
    or sequence (listing the valid ones) and FileNotFoundError for a missing motion file.
    """
    from mocap_gym.datasets.formats.disk import load_sequence as _load

    def load_sequence(path: Path) -> Sequence:
        seq = _load(path)
        seq.name = name  # as asked: the cache entry is shared with the versioned name
        return seq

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
        subject_faces=v.subject_faces,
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
            _cmu_file(_motions_dir(motions_dir, family), family, a)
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
