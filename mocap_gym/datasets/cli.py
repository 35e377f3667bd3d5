"""``python -m mocap_gym.data``: inspect and visualise sequences on disk.

Subcommands:

* ``info WHAT [--json]``: ``WHAT`` is a sequence folder (its summary,
  :func:`mocap_gym.datasets.formats.disk.info`), a suite sequence (``builtin-small/S1_walking``)
  or a whole suite (``builtin-small@harsh``): a table, one row per sequence, of frames and mask
  quality against the exact silhouettes (IoU, precision, recall: the mean over frames and the
  worst frame; :func:`mocap_gym.datasets.synthetic.noise.sequence_mask_quality`). Suite
  sequences are generated into the cache first if missing.
* ``show WHAT --frames A:B --out FILE [--poses FILE.npy|.csv] [--backend fast] [--cameras ...]``:
  an overlay of images (when the folder has them), foreground masks and, with a pose file, the
  tracking model's silhouettes, one tile per camera. ``--out`` ending in ``.png``/``.jpg`` writes
  one frame (``--frames A`` or a range of one frame); ``.mp4``/``.avi`` a video of the range.
  Colours: mask only red, model only blue, both green; without poses the mask is green.
  ``WHAT``: a sequence folder or a suite sequence name.
* ``generate``: registered by ``mocap_gym.datasets.generate.add_generate_parser(sub)`` when that
  module exists (:data:`GENERATE_MODULE`); the function adds a subparser and sets its ``func``
  (``func(args) -> int``) with ``set_defaults``.

Pose files: (N, 51) full poses (radians, mm), one row per sequence frame (N = T) or per shown
frame (N = B - A); ``.npy`` or ``.csv`` (comma separated, ``#`` comments, an optional header line).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
from pathlib import Path

import cv2
import numpy as np

from mocap_gym._values import real_array

#: Module that provides ``add_generate_parser(sub)`` for the ``generate`` subcommand.
GENERATE_MODULE = "mocap_gym.datasets.generate"
_COLORS_BGR = {"mask": (40, 40, 230), "model": (230, 90, 30), "both": (60, 200, 60)}
_IMAGE_EXTS = (".png", ".jpg", ".jpeg")
_VIDEO_EXTS = {".mp4": "mp4v", ".avi": "MJPG"}


# ----------------------------------------------------------------------------------- helpers
def parse_frames(text: str, n: int) -> range:
    """``"A"``, ``"A:B"`` (B excluded), ``":B"``, ``"A:"`` -> a range within [0, n)."""
    try:
        if ":" in text:
            a, b = text.split(":", 1)
            start = int(a) if a.strip() else 0
            stop = int(b) if b.strip() else n
        else:
            start = int(text)
            stop = start + 1
    except ValueError as exc:
        raise ValueError(f"--frames must be A or A:B (integers), got {text!r}") from exc
    if not 0 <= start < stop <= n:
        raise ValueError(f"--frames {text!r} must satisfy 0 <= A < B <= {n} (the sequence length)")
    return range(start, stop)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def load_poses(path: str | Path) -> np.ndarray:
    """(N, 51) float64 poses from ``.npy`` or ``.csv``; ValueError naming the file otherwise."""
    p = Path(path)
    if p.suffix.lower() == ".npy":
        try:
            poses = np.load(p, allow_pickle=False)
        except (OSError, ValueError, EOFError) as exc:  # EOFError: an empty or cut file
            raise ValueError(f"{p}: unreadable .npy pose file ({exc})") from exc
    elif p.suffix.lower() == ".csv":
        try:
            lines = p.read_text(encoding="utf-8").splitlines()
        except OSError as exc:
            raise ValueError(f"{p}: cannot read pose file ({exc})") from exc
        rows = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
        if rows and not any(_is_number(x) for x in rows[0].split(",")):
            rows = rows[1:]  # a header line (no cell is a number)
        try:
            poses = np.array([[float(x) for x in r.split(",")] for r in rows])
        except ValueError as exc:
            raise ValueError(f"{p}: every entry of a pose CSV must be a number ({exc})") from exc
    else:
        raise ValueError(f"{p}: pose files must be .npy or .csv")
    poses = real_array(poses, f"{p}: poses (radians, mm)")  # no NaN, inf, bool or complex
    if poses.ndim == 1:
        poses = poses[None]
    if poses.ndim != 2 or poses.shape[1] != 51 or len(poses) == 0:
        raise ValueError(f"{p}: poses must be (N, 51) full poses, N >= 1, got shape {poses.shape}")
    return poses


def overlay_tile(
    mask: np.ndarray, model: np.ndarray | None, image: np.ndarray | None
) -> np.ndarray:
    """One camera's (H, W, 3) uint8 BGR overlay: image dimmed to half, masks colour-coded."""
    h, w = mask.shape
    if image is None:
        out = np.zeros((h, w, 3), np.float32)
    else:
        img = image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        out = img.astype(np.float32) * 0.5
    layers = (
        [(mask, "both")]
        if model is None
        else [(mask & ~model, "mask"), (model & ~mask, "model"), (mask & model, "both")]
    )
    for sel, key in layers:
        out[sel] = 0.35 * out[sel] + 0.65 * np.array(_COLORS_BGR[key], np.float32)
    return np.clip(out, 0, 255).astype(np.uint8)


def compose_grid(tiles: list[np.ndarray], names: list[str], label: str) -> np.ndarray:
    """Tiles (H, W, 3) in a near-square grid with camera names and a caption line."""
    v = len(tiles)
    cols = math.ceil(math.sqrt(v))
    rows = math.ceil(v / cols)
    h, w = tiles[0].shape[:2]
    scale = max(0.3, min(w, h) / 400)
    bar = max(14, int(22 * scale))
    grid = np.zeros((rows * h + bar, cols * w, 3), np.uint8)
    for i, (tile, name) in enumerate(zip(tiles, names, strict=True)):
        r, c = divmod(i, cols)
        y, x = r * h, c * w
        grid[y : y + h, x : x + w] = tile
        cv2.putText(grid, name, (x + 3, y + bar - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.5 * scale,
                    (255, 255, 255), 1, cv2.LINE_AA)  # fmt: skip
    cv2.putText(grid, label, (3, rows * h + bar - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.45 * scale,
                (255, 255, 255), 1, cv2.LINE_AA)  # fmt: skip
    return grid


# ----------------------------------------------------------------------------------- commands
def _open(what: str):
    """A sequence folder, else a suite sequence name (generated into the cache if missing)."""
    from mocap_gym.datasets.formats.disk import load_sequence
    from mocap_gym.datasets.suites import get_sequence

    if Path(what).exists():
        return load_sequence(what)
    try:
        return get_sequence(what)
    except ValueError as exc:
        raise ValueError(f"{what}: no such sequence folder, nor a suite sequence ({exc})") from None


def _quality_table(names: list[str], as_json: bool) -> int:
    from mocap_gym.datasets.suites import get_sequence
    from mocap_gym.datasets.synthetic.noise import sequence_mask_quality

    rows = []
    for name in names:
        seq = get_sequence(name)
        rows.append({"sequence": name, "frames": len(seq), **sequence_mask_quality(seq)})
    if as_json:
        print(json.dumps(rows, indent=2))
        return 0
    width = max(len(r["sequence"]) for r in rows)
    print(f"{'sequence':<{width}}  frames  IoU mean/worst  precision mean/worst  recall mean/worst")
    for r in rows:
        print(
            f"{r['sequence']:<{width}}  {r['frames']:>6}  {r['iou_mean']:.3f} / {r['iou_min']:.3f}"
            f"   {r['precision_mean']:.3f} / {r['precision_min']:.3f}        "
            f"{r['recall_mean']:.3f} / {r['recall_min']:.3f}"
        )
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    from mocap_gym.datasets.formats.disk import info

    what = args.path
    if not Path(what).exists():
        from mocap_gym.datasets.suites import parse_name, sequence_names

        try:
            if "/" in what:
                parse_name(what)  # raises for an unknown name, listing the valid parts
                names = [what]
            else:
                names = sequence_names(what)
        except ValueError as exc:
            raise ValueError(
                f"{what}: no such sequence folder, nor a suite or suite sequence ({exc})"
            ) from None
        return _quality_table(names, args.json)
    summary = info(what)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    width = max(len(k) for k in summary)
    for k, v in summary.items():
        if k == "disk_bytes":
            v = f"{v / 1e6:.2f} MB"
        elif k == "markers_known":
            v = f"{100 * v:.1f} %"
        elif k == "duration_s":
            v = f"{v:.2f} s"
        print(f"{k:<{width}}  {v}")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    if args.fps is not None and not (math.isfinite(args.fps) and args.fps > 0):
        raise ValueError(f"--fps must be a positive frame rate, got {args.fps}")
    if args.cameras is not None and not [c for c in args.cameras.split(",") if c.strip()]:
        raise ValueError(f"--cameras must name at least one camera, got {args.cameras!r}")
    seq = _open(args.path)
    frames = parse_frames(args.frames, len(seq))
    out = Path(args.out)
    ext = out.suffix.lower()
    if ext not in _IMAGE_EXTS and ext not in _VIDEO_EXTS:
        raise ValueError(f"--out must end in {(*_IMAGE_EXTS, *_VIDEO_EXTS)}, got {out.name!r}")
    if ext in _IMAGE_EXTS and len(frames) != 1:
        raise ValueError(
            f"--out {out.name} is an image: show one frame (--frames A), or write .mp4/.avi "
            f"for the {len(frames)} frames {args.frames}"
        )
    names = list(seq.rig.names)
    cam_idx = list(range(len(names)))
    if args.cameras:
        wanted = [c.strip() for c in args.cameras.split(",") if c.strip()]
        unknown = [c for c in wanted if c not in names]
        if unknown:
            raise ValueError(f"--cameras {unknown} not in the sequence's cameras {names}")
        cam_idx = [names.index(c) for c in wanted]
    renderer = None
    poses = None
    if args.poses:
        poses = load_poses(args.poses)
        if len(poses) == len(seq):
            poses = poses[frames.start : frames.stop]
        elif len(poses) != len(frames):
            raise ValueError(
                f"{args.poses}: {len(poses)} poses; expected one per sequence frame ({len(seq)}) "
                f"or per shown frame ({len(frames)})"
            )
        from mocap_gym.body.mesh import load_body
        from mocap_gym.rendering import make_renderer

        renderer = make_renderer(args.backend, seq.rig, load_body(args.body))
    writer = None
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        batch = 16
        for b0 in tqdm(range(0, len(frames), batch), desc="overlay", unit="batch",
                       disable=len(frames) <= batch or args.quiet):  # fmt: skip
            ts = list(frames[b0 : b0 + batch])
            model = None if renderer is None else renderer.render(poses[b0 : b0 + len(ts)])
            for i, t in enumerate(ts):
                masks = seq.masks(t)
                images = seq.images(t)
                tiles = [
                    overlay_tile(
                        masks[v],
                        None if model is None else model[i, v],
                        None if images is None else images[v],
                    )
                    for v in cam_idx
                ]
                legend = (
                    "mask" if model is None else "red: mask only  blue: model only  green: both"
                )
                grid = compose_grid(
                    tiles, [names[v] for v in cam_idx], f"{seq.name} t={t}  {legend}"
                )
                if ext in _IMAGE_EXTS:
                    if not cv2.imwrite(str(out), grid):
                        raise ValueError(f"{out}: OpenCV could not write the image")
                    continue
                if writer is None:
                    hh, ww = grid.shape[:2]
                    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*_VIDEO_EXTS[ext]),
                                             args.fps or seq.fps, (ww, hh), True)  # fmt: skip
                    if not writer.isOpened():
                        raise ValueError(f"{out}: OpenCV cannot write {ext} video here")
                writer.write(grid)
    finally:
        if writer is not None:
            writer.release()
        if renderer is not None:
            renderer.close()
        seq.close()
    if not args.quiet:
        print(f"wrote {out} ({len(frames)} frame{'s' if len(frames) > 1 else ''})")
    return 0


# ----------------------------------------------------------------------------------- parser
def _add_generate(sub: argparse._SubParsersAction) -> None:
    try:
        mod = importlib.import_module(GENERATE_MODULE)
    except ModuleNotFoundError as exc:
        if exc.name != GENERATE_MODULE:
            raise  # the module exists but one of its imports is missing: a real error
        p = sub.add_parser("generate", help=f"(unavailable: {GENERATE_MODULE} is not installed)")
        p.set_defaults(func=lambda a: _unavailable())
        return
    mod.add_generate_parser(sub)


def _unavailable() -> int:
    print(f"generate: {GENERATE_MODULE} is not part of this installation", file=sys.stderr)
    return 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m mocap_gym.data",
        description="Inspect, visualise and generate mocap_gym sequences (docs/format.md).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser(
        "info",
        help="print a sequence folder's summary, or the mask quality of suite sequences",
        description=(
            "Print the summary of a sequence folder, or the mask quality (IoU, precision, "
            "recall against the exact silhouettes: mean and worst frame) of a suite sequence or "
            "of every sequence of a suite (e.g. builtin-small, builtin-small@harsh)."
        ),
    )
    p.add_argument("path", metavar="WHAT", help="sequence folder, SUITE/SEQUENCE, or SUITE")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser(
        "show",
        help="write an overlay image or video of masks, images and model silhouettes",
        description=(
            "Overlay of a sequence's images (if stored), masks and, with --poses, the model's "
            "silhouettes: red = mask only, blue = model only, green = both."
        ),
    )
    p.add_argument("path", metavar="WHAT", help="sequence folder or SUITE/SEQUENCE")
    p.add_argument("--frames", default="0", help="A (one frame) or A:B (B excluded); default 0")
    p.add_argument("--out", required=True, help="output .png/.jpg (one frame) or .mp4/.avi")
    p.add_argument("--poses", help="(N, 51) full poses, .npy or .csv (N = T or B - A)")
    p.add_argument("--backend", default="fast", help="silhouette renderer backend (default fast)")
    p.add_argument("--body", default="model", help="body model to render (default 'model')")
    p.add_argument("--cameras", help="comma-separated camera names (default all)")
    p.add_argument("--fps", type=float, help="video frame rate (default: the sequence's)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    p.set_defaults(func=cmd_show)
    _add_generate(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as exc:  # bad input, missing or unreadable files
        print(f"error: {exc}", file=sys.stderr)
        return 2
