"""Wall time per frame of each protocol of ``examples/aids_ablation_real.toml``, interleaved.

python examples/aids_wall_time.py [--budget 500] [--frames 10] [--repeats 3]

Each protocol and algorithm tracks the first frames of builtin-small/S1_walking, round-robin,
so that a changing machine load hits every protocol alike; prints, per algorithm, the median
wall time per frame relative to ``fair`` and fair's seconds per frame (JSON).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mocap_gym import get_sequence, track
from mocap_gym.bench.grid import Grid

ALGORITHMS = ("h-cmaes", "h-pso", "h-de", "apf", "psapf")


def wall_times(budget: int, frames: int, repeats: int, algorithms=ALGORITHMS) -> dict:
    grid = Grid.load(Path(__file__).with_name("aids_ablation_real.toml"))
    protocols = {p.name: p for p in grid.protocols}
    seq = get_sequence("builtin-small/S1_walking")
    times: dict[tuple[str, str], list[float]] = {(p, a): [] for p in protocols for a in algorithms}
    for rep in range(repeats):
        for a in algorithms:
            for name, protocol in protocols.items():
                t = time.perf_counter()
                track(seq, a, protocol=protocol, budget=budget, frames=range(frames), seed=rep)
                times[(name, a)].append((time.perf_counter() - t) / frames)
    out = {}
    for a in algorithms:
        base = float(np.median(times[("fair", a)]))
        out[a] = {p: round(float(np.median(times[(p, a)])) / base, 2) for p in protocols}
        out[a]["fair_s_per_frame"] = round(base, 3)
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--budget", type=int, default=500)
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    out = wall_times(a.budget, a.frames, a.repeats)
    print(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
