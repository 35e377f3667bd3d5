"""The shipped real-motion asset: three CMU clips retargeted onto our three recorded subjects.

``assets/cmu_motion.npz`` holds, for each subject ``S1..S3`` (:data:`mocap_gym.body.mesh.SUBJECTS`)
and each action, the clip retargeted onto that subject's body by :func:`~.load_motion` (the
project's BVH reader and retargeter: T-pose frame dropped, resampled to 60 fps, centred on the
origin, feet on the floor) as full poses ``(T, 51)`` float32, mm / radians:

==========  ============  =================================  ==========
action      clip          CMU subject / trial                frames
==========  ============  =================================  ==========
walking     ``07_01.bvh`` subject 7, trial 1 (walk)          158
gesturing   ``111_37.bvh`` subject 111, trial 37 (wave)      162
boxing      ``80_10.bvh`` subject 80, trial 10 (boxing)      387
==========  ============  =================================  ==========

Arrays are named ``SUBJECT_ACTION`` (``"S2_boxing"``); ``meta`` (a JSON string) records each
source file's SHA-256, the frame rate and the retargeting's figures. The data come from the CMU
Graphics Lab Motion Capture Database (mocap.cs.cmu.edu), in B. Hahne's "cgspeed" BVH
conversion; see the README's data section for the credit its licence asks.

Nothing is fetched at run time. The asset is built from the three BVH files, deterministically
(fixed zip timestamps, arrays written in a fixed order)::

    python -m mocap_gym.datasets.motion.cmu_asset ../shared/motions

:func:`load_cmu_motion` reads it; a missing or damaged asset raises an error that gives this
command.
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

#: Bump when the asset's content changes (it is part of the suites' cache keys).
ASSET_VERSION = 1
FPS = 60.0
SUBJECTS: tuple[str, ...] = ("S1", "S2", "S3")
#: The clip of each action (files of the CMU folder).
CLIPS: dict[str, str] = {"walking": "07_01.bvh", "gesturing": "111_37.bvh", "boxing": "80_10.bvh"}
REBUILD = "python -m mocap_gym.datasets.motion.cmu_asset FOLDER_OF_CMU_BVH_CLIPS"


def asset_path() -> Path:
    """Where the shipped asset lives (inside the package)."""
    return Path(str(resources.files("mocap_gym.datasets.motion") / "assets" / "cmu_motion.npz"))


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def build(folder: str | Path) -> dict[str, np.ndarray]:
    """Retarget the three clips in ``folder`` onto S1..S3 → {name: array} (see the docstring)."""
    from mocap_gym.body.mesh import load_body
    from mocap_gym.datasets.motion import load_motion

    folder = Path(folder)
    missing = [f for f in CLIPS.values() if not (folder / f).is_file()]
    if missing:
        raise FileNotFoundError(
            f"{folder}: missing {', '.join(missing)}; the folder must hold the CMU BVH clips "
            f"{', '.join(CLIPS.values())}"
        )
    meta: dict = {
        "asset_version": ASSET_VERSION,
        "fps": FPS,
        "source": "CMU Graphics Lab Motion Capture Database (mocap.cs.cmu.edu), cgspeed BVH",
        "clips": {a: {"file": f, "sha256": _sha256(folder / f)} for a, f in CLIPS.items()},
        "retarget": {},
    }
    out: dict[str, np.ndarray] = {}
    for subject in SUBJECTS:
        body = load_body(subject)
        for action, f in CLIPS.items():
            motion = load_motion(folder / f, body, fps=FPS)
            out[f"{subject}_{action}"] = np.asarray(motion.poses, np.float32)
            meta["retarget"][f"{subject}_{action}"] = {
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


@cache
def _load(path: str) -> dict[str, np.ndarray]:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(
            f"{p}: the built-in motion asset is missing; rebuild it with `{REBUILD}` "
            "(the clips are 07_01.bvh, 111_37.bvh, 80_10.bvh)"
        )
    try:
        with np.load(p, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
        meta = json.loads(str(data["meta"]))
        names = [f"{s}_{a}" for s in SUBJECTS for a in CLIPS]
        for n in names:
            a = data[n]
            if a.ndim != 2 or a.shape[1] != 51 or not np.all(np.isfinite(a)):
                raise ValueError(f"array {n} is {a.shape}, expected finite (T, 51)")
        if meta.get("asset_version") != ASSET_VERSION:
            raise ValueError(f"asset version {meta.get('asset_version')}, expected {ASSET_VERSION}")
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as e:
        raise ValueError(
            f"{p}: the built-in motion asset is damaged ({type(e).__name__}: {e}); rebuild it "
            f"with `{REBUILD}`"
        ) from None
    data["meta"] = meta  # type: ignore[assignment]
    return data


def load_cmu_motion(subject: str, action: str) -> np.ndarray:
    """Full poses (T, 51) float64, mm / radians, at 60 fps: ``action`` retargeted onto ``subject``.

    FileNotFoundError (missing asset) or ValueError (damaged asset) say how to rebuild it.
    """
    if subject not in SUBJECTS or action not in CLIPS:
        raise ValueError(
            f"no built-in motion for {subject!r} {action!r}; subjects are {list(SUBJECTS)}, "
            f"actions {list(CLIPS)}"
        )
    return np.asarray(_load(str(asset_path()))[f"{subject}_{action}"], np.float64)


def asset_meta() -> dict:
    """The asset's ``meta`` record (source files' SHA-256, fps, retargeting figures)."""
    return dict(_load(str(asset_path()))["meta"])  # type: ignore[arg-type]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m mocap_gym.datasets.motion.cmu_asset",
        description="Build the shipped motion asset from the three CMU BVH clips.",
    )
    parser.add_argument("folder", type=Path, help="folder holding " + ", ".join(CLIPS.values()))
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
