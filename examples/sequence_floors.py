"""How much tracking can a sequence show? Holding still against the fitness's own optimum.

python examples/sequence_floors.py --suite builtin-small [--geometry skinned] [--every 10]

For each sequence of a suite (``SUITE[@NOISE]``, e.g. ``builtin-small@exact``), over all its
frames: the error of holding the start pose (no tracking, :func:`mocap_gym.hold_baseline`) and
the error of the fitness's best pose near the truth (a long search started at the truth, on every
``--every``-th frame; :func:`mocap_gym.optimum_baseline`), with the tracking model's
``--geometry`` and the layout's DOF. A tracker is not expected below the optimum's error: where
``optimum / hold`` is above 0.5, no tracker can be expected to halve holding still on that
sequence with these masks and this model. Prints a markdown table.
"""

from __future__ import annotations

import argparse

import numpy as np

from mocap_gym import SequenceProblem, get_sequence, hold_baseline, optimum_baseline
from mocap_gym.datasets.suites import sequence_names
from mocap_gym.tracking.optimum import OPTIMUM_EVALUATIONS


def floors(name: str, layout: str, geometry: str, every: int, seed: int, evaluations: int) -> dict:
    """One sequence: ``sequence``, ``hold_mm``, ``optimum_mm``, ``optimum_over_hold``, ``searched``."""
    problem = SequenceProblem(get_sequence(name), layout=layout, geometry=geometry)
    hold = float(np.nanmean(hold_baseline(problem)))
    opt = optimum_baseline(problem, every=every, seed=seed, evaluations=evaluations)
    return {
        "sequence": name.rsplit("/", 1)[-1],
        "hold_mm": hold,
        "optimum_mm": opt.mean_error_mm,
        "optimum_over_hold": opt.mean_error_mm / hold,
        "searched": len(opt.frames),
    }


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", default="builtin-small")
    ap.add_argument("--layout", default="39")
    ap.add_argument("--geometry", default="parts", help="tracking-model geometry (parts, skinned)")
    ap.add_argument("--every", type=int, default=10, help="search every k-th frame (default 10)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--evaluations",
        type=int,
        default=OPTIMUM_EVALUATIONS,
        help=f"of each frame's search (default {OPTIMUM_EVALUATIONS})",
    )
    ap.add_argument("--sequences", default=None, help="comma-separated names (default: all)")
    a = ap.parse_args(argv)
    names = sequence_names(a.suite)
    if a.sequences:
        wanted = {s.strip() for s in a.sequences.split(",")}
        names = [n for n in names if n.rsplit("/", 1)[-1] in wanted]
        if not names:
            raise SystemExit(f"--sequences {a.sequences!r}: none of them is in {a.suite}")
    print(f"{a.suite}, {a.layout} DOF, geometry {a.geometry}, optimum on every {a.every}th frame")
    print("| sequence | hold (mm) | optimum (mm) | optimum / hold |")
    print("|---|---|---|---|")
    rows = []
    for name in names:
        r = floors(name, a.layout, a.geometry, a.every, a.seed, a.evaluations)
        rows.append(r)
        print(
            f"| {r['sequence']} | {r['hold_mm']:.1f} | {r['optimum_mm']:.1f} | "
            f"{r['optimum_over_hold']:.2f} |",
            flush=True,
        )
    return rows


if __name__ == "__main__":
    main()
