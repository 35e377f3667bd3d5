"""``python -m mocap_gym.bench cost``: project a grid's wall time from measured per-frame cost.

Every (protocol, algorithm, options, layout, budget) cell of the grid tracks a few frames of one of
the grid's sequences, under the cell's protocol, on this machine (one process, BLAS on one thread, as the bench's workers do);
the median seconds per frame of each cell, times the grid's frames per cell (sequences × seeds ×
frames per sequence), gives the grid's CPU time, and its wall time on N cores assuming the runs
spread evenly (they are independent, so the process pool and Dask scale them). Frames per
sequence: the grid's ``frames`` if set, else the length of the sampled sequence (every sequence
is assumed as long; ``--frames-per-sequence`` overrides).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from mocap_gym.bench.cli import one_line, positive_int


def measure_cells(grid, sample_frames: int = 3, sequence_ref: str | None = None) -> list[dict]:
    """Median seconds per frame of every (protocol, algorithm, options, layout, budget) cell of
    ``grid``, each tracked under its protocol (radii, fitness, rules)."""
    from mocap_gym.datasets.resolver import load_source
    from mocap_gym.problem import SequenceProblem
    from mocap_gym.problem.solver import sequence_problem
    from mocap_gym.tracking.tracker import track

    runs = grid.runs()
    spec = next((r for r in runs if sequence_ref in (None, r.sequence_ref, r.sequence)), None)
    if spec is None:
        raise ValueError(f"sequence {sequence_ref!r} is not in the grid")
    seq = load_source(spec.source)
    n = min(int(sample_frames), len(seq))
    if n < 1:
        raise ValueError("sample_frames must be >= 1")
    cells: dict[tuple, dict] = {}
    problems: dict[tuple, SequenceProblem] = {}
    for r in runs:
        key = (r.protocol, r.algorithm, r.options, r.layout, r.budget)
        if key in cells:
            continue
        proto = r.protocol_object()
        where = (r.layout, r.protocol)
        if where not in problems:
            problems[where] = sequence_problem(
                seq, proto, layout=r.layout, backend=r.backend, resolution=r.resolution,
                model_subject=r.model_subject,
            )  # fmt: skip
            track(problems[where], "random", protocol=proto, budget=10, frames=range(1))  # warm-up
        res = track(
            problems[where], r.optimizer, json.loads(r.options), protocol=proto,
            budget=r.budget, hierarchy="paper" if r.hierarchical else None, seed=0,
            frames=range(n),
        )  # fmt: skip
        cells[key] = {
            "protocol": r.protocol,
            "algorithm": r.algorithm,
            "options": r.options,
            "layout": r.layout,
            "budget": r.budget,
            "s_per_frame": float(np.median(res.wall_s)),
        }
    return list(cells.values())


def project(grid, cells: list[dict], frames_per_sequence: int, cores: int) -> dict:
    """The grid's CPU hours and wall hours on ``cores`` from measured ``cells``."""
    n_seq = len(grid.expanded_sequences())
    n_seeds = len(grid.seed_indices())
    per_cell_frames = n_seq * n_seeds * frames_per_sequence
    cpu_s = sum(c["s_per_frame"] for c in cells) * per_cell_frames
    return {
        "cells": len(cells),
        "sequences": n_seq,
        "seeds": n_seeds,
        "frames_per_sequence": frames_per_sequence,
        "frames_per_cell": per_cell_frames,
        "cpu_hours": cpu_s / 3600.0,
        "cores": cores,
        "wall_hours": cpu_s / 3600.0 / cores,
    }


def register_cost(sub) -> None:
    p = sub.add_parser(
        "cost",
        help="project a grid's wall time from measured per-frame cost",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--preset", help="a shipped grid (see `list presets`)")
    src.add_argument("--config", type=Path, help="a grid file (.toml, .yaml)")
    p.add_argument(
        "--cores", type=positive_int, default=40, help="cores to project onto (default 40)"
    )
    p.add_argument("--sample-frames", type=positive_int, default=3, help="frames tracked per cell")
    p.add_argument("--sequence", default=None, help="the grid sequence to sample (default: first)")
    p.add_argument("--frames-per-sequence", type=positive_int, default=None)
    p.add_argument("--json", type=Path, default=None, help="write cells and projection here")
    p.set_defaults(func=cmd_cost)


def cmd_cost(args: argparse.Namespace) -> int:
    from mocap_gym.bench.grid import Grid
    from mocap_gym.bench.run_spec import GridError
    from mocap_gym.datasets.suites import get_sequence  # noqa: F401  (fail early if absent)

    try:
        grid = Grid.preset(args.preset) if args.preset else Grid.load(args.config)
        grid.validate()
    except (GridError, ValueError) as e:
        print(f"error: {one_line(str(e))}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    cells = measure_cells(grid, args.sample_frames, args.sequence)
    fr = grid.frame_range()
    if args.frames_per_sequence is not None:
        fps = int(args.frames_per_sequence)
    elif fr is not None and fr[1] is not None:
        fps = fr[1] - fr[0]
    else:
        from mocap_gym.datasets.resolver import load_source

        spec = grid.runs()[0]
        fps = len(load_source(spec.source))
    proj = project(grid, cells, fps, args.cores)
    print(f"{'protocol':>12} {'algorithm':>12} {'layout':>6} {'budget':>6} {'s/frame':>8}")
    for c in cells:
        print(
            f"{c['protocol']:>12} {c['algorithm']:>12} {c['layout']:>6} {c['budget']:>6} "
            f"{c['s_per_frame']:8.3f}"
        )
    print(
        f"grid {grid.name!r}: {proj['cells']} cells x {proj['frames_per_cell']} frames "
        f"({proj['sequences']} sequences x {proj['seeds']} seeds x {fps} frames) = "
        f"{proj['cpu_hours']:.1f} CPU-hours; on {args.cores} cores about "
        f"{proj['wall_hours']:.1f} h (measured in {time.perf_counter() - t0:.0f} s)"
    )
    if args.json:
        args.json.write_text(json.dumps({"cells": cells, "projection": proj}, indent=1))
    return 0
