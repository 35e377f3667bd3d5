"""Track a built-in sequence with H-CMAES (hierarchical CMA-ES) and print the per-frame error.

python examples/track_hcmaes.py --sequence builtin-small/S1_walking --budget 500
"""

from __future__ import annotations

import argparse

from mocap_gym.datasets.suites import get_sequence
from mocap_gym.tracking.tracker import track


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequence", default="builtin-small/S1_walking")
    parser.add_argument("--budget", type=int, default=500, help="fitness evaluations per frame")
    parser.add_argument("--layout", default="39", choices=["28", "39", "51"])
    parser.add_argument("--frames", type=int, default=None, help="track only the first N frames")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    sequence = get_sequence(args.sequence)
    frames = None if args.frames is None else range(min(args.frames, len(sequence)))
    result = track(
        sequence, "h-cmaes", layout=args.layout, budget=args.budget, seed=args.seed, frames=frames
    )
    print(f"{'frame':>5} {'error_mm':>9} {'fitness':>8} {'evals':>6} {'wall_s':>7}")
    for t, e, f, n, w in zip(
        result.frames,
        result.error_mm,
        result.fitness,
        result.evaluations,
        result.wall_s,
        strict=True,
    ):
        print(f"{t:5d} {e:9.1f} {f:8.4f} {n:6d} {w:7.2f}")
    print(result.summary())


if __name__ == "__main__":
    main()
