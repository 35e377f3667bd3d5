"""The shipped real-motion asset: four CMU clips retargeted onto our three recorded subjects.

``assets/cmu_motion.npz`` holds, for each subject ``S1..S3`` (:data:`mocap_gym.body.mesh.SUBJECTS`)
and each clip of :data:`CLIPS`, the clip retargeted onto that subject's body by :func:`~.load_motion`
(the project's BVH reader and retargeter: T-pose frame dropped, resampled to 60 fps, centred on
the origin, feet on the floor) as full poses ``(T, 51)`` float32, mm / radians:

==============  =============================================  ==========  ====================
clip            CMU subject / trial                            frames      used by
==============  =============================================  ==========  ====================
``07_01.bvh``   subject 7, trial 1 (walk)                      158         walking
``80_10.bvh``   subject 80, trial 10 (boxing)                  387         boxing
``111_37.bvh``  subject 111, trial 37 (wave of one hand)       162         gesturing, v2 and v3
``143_25.bvh``  subject 143, trial 25 ("Waving": one hand,     329         gesturing, v4
                then both hands above the head)
==============  =============================================  ==========  ====================

Arrays are named ``SUBJECT_CLIP`` (``"S2_80_10"``: the file name without ``.bvh``); ``meta`` (a
JSON string) records each source file's SHA-256, the frame rate and the retargeting's figures.
Which clip a suite takes for an action is the suite family's (``Family.clips`` in
:mod:`mocap_gym.datasets.suite_names`). The data come from the CMU Graphics Lab Motion Capture
Database (mocap.cs.cmu.edu), in B. Hahne's "cgspeed" BVH conversion; see the README's data
section for the credit its licence asks.

Nothing is fetched at run time. The asset is built from the four BVH files, deterministically
(fixed zip timestamps, arrays written in a fixed order)::

    python -m mocap_gym.datasets.motion.cmu_asset ../shared/motions

:func:`load_cmu_motion` reads it; a missing or damaged asset, or one built from another set of
clips, raises an error that gives this command.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import zipfile
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = [
    "ASSET_VERSION",
    "CLIPS",
    "SUBJECTS",
    "asset_meta",
    "asset_path",
    "build",
    "load_cmu_motion",
    "save",
]

#: Bump when the retargeting of a clip changes (it is part of the suites' cache keys; a clip
#: added to :data:`CLIPS` leaves the others' poses, and the sequences made from them, as they were).
ASSET_VERSION = 1
FPS = 60.0
SUBJECTS: tuple[str, ...] = ("S1", "S2", "S3")
#: The clips the asset holds (files of the CMU folder, ``../shared/motions/README.md``).
CLIPS: tuple[str, ...] = ("07_01.bvh", "80_10.bvh", "111_37.bvh", "143_25.bvh")
REBUILD = "python -m mocap_gym.datasets.motion.cmu_asset FOLDER_OF_CMU_BVH_CLIPS"


def _array_name(subject: str, clip: str) -> str:
    return f"{subject}_{clip.removesuffix('.bvh')}"


def asset_path() -> Path:
    """Where the shipped asset lives (inside the package)."""
    return Path(str(resources.files("mocap_gym.datasets.motion") / "assets" / "cmu_motion.npz"))


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def build(folder: str | Path) -> dict[str, np.ndarray]:
    """Retarget the clips of :data:`CLIPS` in ``folder`` onto S1..S3 → {name: array} (see the
    module docstring)."""
    from mocap_gym.body.mesh import load_body
    from mocap_gym.datasets.motion import load_motion

    folder = Path(folder)
    missing = [f for f in CLIPS if not (folder / f).is_file()]
    if missing:
        raise FileNotFoundError(
            f"{folder}: missing {', '.join(missing)}; the folder must hold the CMU BVH clips "
            f"{', '.join(CLIPS)}"
        )
    meta: dict = {
        "asset_version": ASSET_VERSION,
        "fps": FPS,
        "source": "CMU Graphics Lab Motion Capture Database (mocap.cs.cmu.edu), cgspeed BVH",
        "clips": {f: {"sha256": _sha256(folder / f)} for f in CLIPS},
        "retarget": {},
    }
    out: dict[str, np.ndarray] = {}
    for subject in SUBJECTS:
        body = load_body(subject)
        for f in CLIPS:
            motion = load_motion(folder / f, body, fps=FPS)
            out[_array_name(subject, f)] = np.asarray(motion.poses, np.float32)
            meta["retarget"][_array_name(subject, f)] = {
                k: round(v, 6) if isinstance(v, float) else v
                for k, v in motion.meta.items()
                if isinstance(v, (int, float, bool, str))
            }
    out["meta"] = np.array(json.dumps(meta, sort_keys=True))
    return out


def save(arrays: dict[str, np.ndarray], path: str | Path) -> None:
    """Write ``arrays`` as a compressed npz whose bytes depend on the arrays only."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, buf.getvalue(), compresslevel=9)


class _OtherClips(ValueError):
    """The asset holds another set of clips than :data:`CLIPS` (its message says how to rebuild)."""


@cache
def _load(path: str) -> dict[str, np.ndarray]:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(
            f"{p}: the built-in motion asset is missing; rebuild it with `{REBUILD}` "
            f"(the clips are {', '.join(CLIPS)})"
        )
    try:
        with np.load(p, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
        meta = json.loads(str(data["meta"]))
        built_from = sorted(meta.get("clips", {}))
        if built_from != sorted(CLIPS):
            raise _OtherClips(
                f"{p}: the built-in motion asset was built from the clips "
                f"{', '.join(built_from) or 'none named'}, this version of mocap_gym needs "
                f"{', '.join(CLIPS)}; rebuild it with `{REBUILD}` (a folder holding those "
                "CMU BVH files, e.g. ../shared/motions)"
            )
        names = [_array_name(s, c) for s in SUBJECTS for c in CLIPS]
        for n in names:
            a = data[n]
            if a.ndim != 2 or a.shape[1] != 51 or not np.all(np.isfinite(a)):
                raise ValueError(f"array {n} is {a.shape}, expected finite (T, 51)")
        if meta.get("asset_version") != ASSET_VERSION:
            raise ValueError(f"asset version {meta.get('asset_version')}, expected {ASSET_VERSION}")
    except _OtherClips:
        raise
    except (OSError, ValueError, KeyError, TypeError, AttributeError, zipfile.BadZipFile) as e:
        raise ValueError(
            f"{p}: the built-in motion asset is damaged ({type(e).__name__}: {e}); rebuild it "
            f"with `{REBUILD}`"
        ) from None
    data["meta"] = meta  # type: ignore[assignment]
    return data


def load_cmu_motion(subject: str, clip: str) -> np.ndarray:
    """Full poses (T, 51) float64, mm / radians, at 60 fps: ``clip`` (a file of :data:`CLIPS`,
    e.g. ``"143_25.bvh"``) retargeted onto ``subject``.

    FileNotFoundError (missing asset) or ValueError (damaged asset, or built from other clips)
    say how to rebuild it.
    """
    if subject not in SUBJECTS or clip not in CLIPS:
        raise ValueError(
            f"no built-in motion for {subject!r} {clip!r}; subjects are {list(SUBJECTS)}, "
            f"clips {list(CLIPS)}"
        )
    return np.asarray(_load(str(asset_path()))[_array_name(subject, clip)], np.float64)


def asset_meta() -> dict:
    """The asset's ``meta`` record (source files' SHA-256, fps, retargeting figures)."""
    return dict(_load(str(asset_path()))["meta"])  # type: ignore[arg-type]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m mocap_gym.datasets.motion.cmu_asset",
        description="Build the shipped motion asset from the four CMU BVH clips.",
    )
    parser.add_argument("folder", type=Path, help="folder holding " + ", ".join(CLIPS))
    parser.add_argument("--out", type=Path, default=None, help="default: the package's asset")
    args = parser.parse_args(argv)
    out = args.out or asset_path()
    try:
        arrays = build(args.folder)
    except (FileNotFoundError, ValueError) as e:
        parser.exit(2, f"error: {e}\n")
    save(arrays, out)
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()
