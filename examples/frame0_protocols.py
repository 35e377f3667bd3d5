"""How far each algorithm leaves a perfect start in one frame, under each protocol.

Frame 0 of a built-in sequence starts at the true pose, so whatever error the frame's estimate
has is what the search itself did to a perfect start: the first population's spread, the box
handling and the estimate rule of the protocol (``docs/protocols.md``). Prints one row per
algorithm and protocol: the mean, min and max frame-0 error (mm, eq. 20) over the sequences and
seeds, and how often the estimate fits the masks worse than the start pose.

    python examples/frame0_protocols.py --sequences builtin-small/S1_walking --seeds 5
"""

from __future__ import annotations

import argparse

import numpy as np

from mocap_gym import get_sequence, track
from mocap_gym.problem import sequence_problem

ALGORITHMS = ("apf", "psapf", "cmaes", "h-cmaes", "de", "h-de", "pso", "h-pso")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--sequences",
        nargs="+",
        default=[f"builtin-small/S{i}_walking" for i in (1, 2, 3)],
    )
    ap.add_argument("--protocols", nargs="+", default=["paper", "mmocap", "fair"])
    ap.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS))
    ap.add_argument("--budget", type=int, default=500)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--layout", default="39")
    args = ap.parse_args(argv)

    print("| protocol | algorithm | mean mm | min mm | max mm | fits worse than the start |")
    print("|---|---|---|---|---|---|")
    for proto in args.protocols:
        problems = {
            name: sequence_problem(get_sequence(name), proto, layout=args.layout)
            for name in args.sequences
        }
        for alg in args.algorithms:
            errors, worse = [], 0
            for sp in problems.values():
                for seed in range(args.seeds):
                    r = track(
                        sp, alg, protocol=proto, budget=args.budget, seed=seed, frames=range(1)
                    )
                    errors.append(r.error_mm[0])
                    start = sp.problem(0, sp.sequence.initial_pose, 1).start_fitness
                    worse += int(r.fitness[0] > start)
            e = np.asarray(errors)
            print(
                f"| {proto} | {alg} | {e.mean():.1f} | {e.min():.1f} | {e.max():.1f} | "
                f"{worse}/{e.size} |"
            )


if __name__ == "__main__":
    main()
