"""``python -m mocap_gym.data generate``: make suites or custom synthetic recordings.

Two forms::

    # a whole suite (or one of its sequences) into the cache, or copied to --out
    python -m mocap_gym.data generate --suite builtin-small
    python -m mocap_gym.data generate --suite builtin-full --workers 8   # 8 processes
    python -m mocap_gym.data generate --suite cmu-full --motions ../shared/motions --out data/
    python -m mocap_gym.data generate --sequence builtin-small/S2_boxing

    # a custom sequence: a motion file, a rig file (CameraRig JSON; default rig if omitted), a
    # subject
    python -m mocap_gym.data generate --motion walk.bvh --rig rig.json --subject S2 \\
        --out data/walk_S2 --frames 0:120 --size 640x480 --seed 3 [--ideal-masks]

Suites and their cache are described in :mod:`mocap_gym.datasets.suites`; recordings in
:mod:`mocap_gym.datasets.synthetic.recording`. Progress bars (tqdm) show on stderr; ``--quiet`` hides them.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

__all__ = ["add_generate_parser", "cmd_generate"]


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"size must be WIDTHxHEIGHT, e.g. 640x480, got {text!r}"
        ) from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"size {w}x{h} out of range (16..8192 per side)")
    return w, h


def _frames(text: str, n: int) -> slice:
    """``A:B`` (B excluded), ``A:`` or ``N`` (the first N frames) of a motion with n frames."""
    try:
        if ":" in text:
            a, b = text.split(":", 1)
            sl = slice(int(a) if a else 0, int(b) if b else n)
        else:
            sl = slice(0, int(text))
    except ValueError:
        raise ValueError(f"--frames must be N, A:B or A:, got {text!r}") from None
    start, stop, _ = sl.indices(n)
    if stop - start < 1:
        raise ValueError(f"--frames {text!r} selects no frame of a motion with {n} frames")
    return slice(start, stop)


def add_generate_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``generate`` subcommand on ``sub`` (the CLI's subparsers)."""
    p = sub.add_parser(
        "generate",
        help="generate a suite or a custom synthetic recording",
        description=__doc__.split("\n\n")[0] + " See mocap_gym.datasets.suites.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--suite", help="a suite, e.g. builtin-small, builtin-full@exact, builtin-v1-small"
    )
    what.add_argument("--sequence", help="one suite sequence, e.g. builtin-small/S1_walking")
    what.add_argument("--motion", type=Path, help="custom: a motion file (.bvh, or .amc + .asf)")
    p.add_argument("--motions", type=Path, help="folder of the CMU clips (cmu suites)")
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help="suites: generate the missing sequences in this many processes (default 1)",
    )
    p.add_argument(
        "--cache", type=Path, help="cache folder (default $MOCAP_GYM_CACHE or ~/.cache/mocap_gym)"
    )
    p.add_argument(
        "--out", type=Path, help="suites: copy the sequences here; custom: the sequence folder"
    )
    p.add_argument(
        "--rig", type=Path, help="custom: CameraRig JSON (default: the default 4-camera rig)"
    )
    p.add_argument("--subject", default="S1", help="custom: recorded subject (default S1)")
    p.add_argument("--asf", type=Path, help="custom: the .asf of an .amc motion")
    p.add_argument("--frames", help="custom: N (first N) or A:B of the motion after resampling")
    p.add_argument("--fps", type=float, default=60.0, help="custom: frame rate (default 60)")
    p.add_argument("--size", type=_size, help="custom: image size WxH (default: the rig's)")
    p.add_argument("--seed", type=int, default=0, help="custom: noise seed (default 0)")
    p.add_argument("--ideal-masks", action="store_true", help="custom: store exact silhouettes")
    p.add_argument("--noise", default="lab",
                   help="custom: mask noise level (exact, lab, bgsub-v1, harsh; default lab, as "
                        "the suites)")  # fmt: skip
    p.add_argument("--joints", default="hinges", choices=["hinges", "free"],
                   help="custom: 'hinges' re-solves elbows and knees as the model's hinges (as "
                        "the version-3 suites; default), 'free' keeps the file's three axes")  # fmt: skip
    p.add_argument("--images", default="png", choices=["png", "jpg", "mp4", "avi", "none"],
                   help="custom: how to store camera images (default png)")  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.add_argument("--quiet", action="store_true", help="no progress bars or summary")
    p.set_defaults(func=cmd_generate)
    return p


def cmd_generate(args: argparse.Namespace) -> int:
    """Run ``generate``; returns the exit status (ValueError/OSError → message, status 2)."""
    try:
        if args.motion is not None:
            return _custom(args)
        return _suite(args)
    except OSError as exc:  # a missing motion file, an unwritable --out
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _suite(args: argparse.Namespace) -> int:
    from mocap_gym.datasets.suites import generate_suite, get_sequence, sequence_names

    progress = not args.quiet
    if args.out is not None and not args.overwrite:  # refuse before generating anything
        names = sequence_names(args.suite) if args.suite is not None else [args.sequence]
        taken = [n for n in names if (args.out / n).exists()]
        if taken:
            raise ValueError(
                f"--out {args.out}: {taken[0]} already exists there; pass --overwrite to replace"
            )
    if args.suite is not None:
        seqs = generate_suite(
            args.suite, args.cache, args.motions, progress=progress, workers=args.workers
        )
    else:
        seqs = [get_sequence(args.sequence, args.cache, args.motions, progress=progress)]
    for s in seqs:
        where = s.path
        if args.out is not None:
            dest = args.out / s.name
            if dest.exists():
                if not args.overwrite:
                    raise ValueError(f"{dest}: already exists; pass --overwrite to replace it")
                shutil.rmtree(dest)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copytree(s.path, dest)
            where = dest
        if not args.quiet:
            q = s.metadata.get("mask_quality", {})
            print(
                f"{s.name}: {len(s)} frames, mask IoU {q.get('iou_mean', float('nan')):.3f} -> {where}"
            )
    return 0


def _custom(args: argparse.Namespace) -> int:
    from mocap_gym.body.mesh import load_body
    from mocap_gym.cameras import CameraRig
    from mocap_gym.cameras.default import default_rig
    from mocap_gym.datasets.motion import load_motion
    from mocap_gym.datasets.motion.retarget import hinge_poses
    from mocap_gym.datasets.synthetic.noise import get_noise
    from mocap_gym.datasets.synthetic.recording import record

    if args.out is None:
        raise ValueError("--motion needs --out (the sequence folder to write)")
    if args.out.exists() and not args.overwrite:
        raise ValueError(f"--out {args.out}: already exists; pass --overwrite to replace it")
    rig = CameraRig.load(args.rig) if args.rig is not None else default_rig()
    if args.size is not None:
        rig = rig.scaled(*args.size)
    noise = get_noise(args.noise)
    body = load_body(args.subject)
    motion = load_motion(args.motion, body, fps=args.fps, asf=args.asf)
    poses = motion.poses
    if args.frames is not None:
        poses = poses[_frames(args.frames, len(poses))]
    if args.joints == "hinges":
        poses = hinge_poses(poses, body)
    seq = record(
        poses, args.subject, rig, seed=args.seed, out=args.out, fps=args.fps,
        ideal_masks=args.ideal_masks or noise.ideal, sensor=noise.sensor,
        background=noise.background_model(),
        images=None if args.images == "none" else args.images,
        overwrite=args.overwrite, progress=not args.quiet,
        metadata={"noise": noise.name, "motion": {"source": str(args.motion), "joints": args.joints,
            **{k: v for k, v in motion.meta.items() if isinstance(v, (int, float, bool, str))}}},
    )  # fmt: skip
    if not args.quiet:
        q = seq.metadata["mask_quality"]
        print(f"{seq.path}: {len(seq)} frames, {len(rig)} cameras, mask IoU {q['iou_mean']:.3f}")
    return 0
