"""The default 4-camera rig: HumanEva-I-like placement of BW1..BW4, 640x480.

Design (all in the world frame, mm, Z up; the subject's centre is about ``(0, 0, 900)``):

====  ========  ==========  ======  ==========  ======  =====  ==================
cam   azimuth   horiz. mm   height  fc px       k1      k2     p1, p2
====  ========  ==========  ======  ==========  ======  =====  ==================
BW1   -8°       4050        1850    590, 592    -0.24   0.10   0.0006, -0.0004
BW2   84°       3900        2000    578, 581    -0.27   0.14   -0.0005, 0.0007
BW3   176°      4150        1750    600, 598    -0.22   0.08   0.0004, 0.0003
BW4   271°      3950        1900    585, 587    -0.25   0.12   -0.0003, -0.0006
====  ========  ==========  ======  ==========  ======  =====  ==================

Every camera looks at ``(0, 0, 900)`` (about 4.1-4.2 m away), roughly 90° apart but not
symmetric, with slightly off-centre principal points and mild barrel distortion like HumanEva's
BW cameras (k1 about -0.2 to -0.3). The focal lengths (about 590 px at 640x480, a 57° x 45°
field of view) are the longest that keep a subject fully visible in every camera while it walks
anywhere in the square ``|x|, |y| <= 1000`` mm: every point of the box ``|x|, |y| <= 1300``,
``0 <= z <= 1950`` mm (root within ±1 m plus 0.3 m of body around it) lands at least 10 px
inside every image. A 1.8 m subject at the centre spans about 52% of the image height.

The rig ships as ``assets/default_rig.json``; regenerate it after changing this table with::

    python -m mocap_gym.cameras.default            # writes the shipped asset
    python -m mocap_gym.cameras.default --check    # exit 1 if the asset is out of date
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
from pathlib import Path

import numpy as np

from mocap_gym.cameras.camera import Camera
from mocap_gym.cameras.rig import CameraRig

__all__ = ["DEFAULT_RIG_PATH", "DEFAULT_TARGET", "default_rig", "make_default_rig"]

#: Where the generated default rig ships inside the package.
DEFAULT_RIG_PATH = Path(__file__).with_name("assets") / "default_rig.json"
#: Point every default camera looks at (mm): the subject's centre.
DEFAULT_TARGET = (0.0, 0.0, 900.0)
_WIDTH, _HEIGHT = 640, 480

# name, azimuth (deg), horizontal distance (mm), height (mm), fc (px), cc (px), kc
_Spec = tuple[str, float, float, float, tuple[float, float], tuple[float, float], tuple[float, ...]]
# fmt: off
_SPECS: tuple[_Spec, ...] = (
    ("BW1", -8.0, 4050.0, 1850.0, (590.0, 592.0), (322.1, 238.6), (-0.24, 0.10, 0.0006, -0.0004, 0.0)),
    ("BW2", 84.0, 3900.0, 2000.0, (578.0, 581.0), (318.7, 241.3), (-0.27, 0.14, -0.0005, 0.0007, 0.0)),
    ("BW3", 176.0, 4150.0, 1750.0, (600.0, 598.0), (320.9, 236.8), (-0.22, 0.08, 0.0004, 0.0003, 0.0)),
    ("BW4", 271.0, 3950.0, 1900.0, (585.0, 587.0), (317.4, 240.2), (-0.25, 0.12, -0.0003, -0.0006, 0.0)),
)
# fmt: on


def make_default_rig() -> CameraRig:
    """Generate the default rig (640x480) from the table in this module's docstring.

    Extrinsics are rounded (R to 1e-12, T to 1e-6 mm) so the shipped JSON is stable across
    platforms.
    """
    cams = []
    for name, az, dist, height, fc, cc, kc in _SPECS:
        a = np.deg2rad(az)
        eye = np.array([dist * np.cos(a), dist * np.sin(a), height])
        cam = Camera.look_at(
            eye, DEFAULT_TARGET, name=name, width=_WIDTH, height=_HEIGHT, fc=fc, cc=cc, kc=kc
        )
        # + 0.0 turns -0.0 into 0.0
        cams.append(cam.replace(R=np.round(cam.R, 12) + 0.0, T=np.round(cam.T, 6) + 0.0))
    return CameraRig(tuple(cams))


@functools.lru_cache(maxsize=1)
def _load_shipped() -> CameraRig:
    return CameraRig.load(DEFAULT_RIG_PATH)


def default_rig(width: int = _WIDTH, height: int = _HEIGHT) -> CameraRig:
    """The shipped default rig (``assets/default_rig.json``), resized to ``width x height``.

    The calibration is for 640x480; other sizes go through :meth:`CameraRig.scaled`
    (e.g. ``default_rig(320, 240)`` for fast rendering).
    """
    rig = _load_shipped()
    if (width, height) == (_WIDTH, _HEIGHT):
        return rig
    return rig.scaled(width, height)


def main(argv: list[str] | None = None) -> int:
    """Command line: write (or ``--check``) the shipped default rig."""
    parser = argparse.ArgumentParser(
        prog="python -m mocap_gym.cameras.default", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_RIG_PATH,
        help="output JSON (default: the shipped asset)",
    )
    parser.add_argument(
        "--check", action="store_true", help="only compare with --out; exit 1 if different"
    )
    args = parser.parse_args(argv)
    rig = make_default_rig()
    if args.check:
        try:
            ok = CameraRig.load(args.out).allclose(rig)
        except (OSError, ValueError) as exc:
            print(f"{args.out}: cannot read ({exc})", file=sys.stderr)
            return 1
        print(f"{args.out}: {'up to date' if ok else 'OUT OF DATE'}")
        return 0 if ok else 1
    os.makedirs(args.out.parent, exist_ok=True)
    rig.save(args.out)
    print(f"wrote {args.out} ({len(rig)} cameras: {', '.join(rig.names)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
