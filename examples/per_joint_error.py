"""Which joints does a tracker get wrong, and how far does each joint move?

python examples/per_joint_error.py --sequence builtin-small/S2_gesturing --algorithm h-de

Tracks one sequence and prints, for each of the 15 virtual joints of eq. 20, the tracker's mean
error and the error of holding the start pose (how far that joint moves from where it started).
Eq. 20 averages the 15: on a sequence where a few joints move and the rest stand still (a wave
of one arm), the mean is set by the still joints, where the tracker's error is the fitness's
noise floor and holding still is nearly exact.
"""

from __future__ import annotations

import argparse

import numpy as np

from mocap_gym import get_sequence, track
from mocap_gym.body.skeleton import MARKERS
from mocap_gym.problem import SequenceProblem, start_pose


def per_joint(
    sequence: str, algorithm: str, budget: int, protocol: str, seed: int, frames: int | None
) -> dict:
    """Per-joint mean error (mm) of the track and of holding the start pose; and both means."""
    seq = get_sequence(sequence)
    fr = None if frames is None else range(min(frames, len(seq)))
    res = track(seq, algorithm, protocol=protocol, budget=budget, seed=seed, frames=fr)
    problem = SequenceProblem(seq, layout=res.layout)
    truth = np.array([problem.sequence.markers[t] for t in res.frames])
    est = problem.body.markers(res.poses)
    held = problem.body.markers(start_pose(seq, int(res.frames[0]))[None])
    return {
        "track": np.linalg.norm(est - truth, axis=2).mean(axis=0),
        "hold": np.linalg.norm(held - truth, axis=2).mean(axis=0),
        "mean": (res.mean_error_mm, float(np.linalg.norm(held - truth, axis=2).mean())),
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sequence", default="builtin-small/S2_gesturing")
    ap.add_argument("--algorithm", default="h-de")
    ap.add_argument("--budget", type=int, default=500)
    ap.add_argument("--protocol", default="fair")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=int, default=None, help="the first N frames (default all)")
    a = ap.parse_args(argv)
    r = per_joint(a.sequence, a.algorithm, a.budget, a.protocol, a.seed, a.frames)
    print(f"{a.algorithm} on {a.sequence}, {a.budget} evaluations, protocol {a.protocol}")
    print(f"{'joint':<12} {'track mm':>9} {'hold mm':>9}")
    for name, t, h in zip(MARKERS, r["track"], r["hold"], strict=True):
        print(f"{name:<12} {t:9.1f} {h:9.1f}")
    print(f"{'mean':<12} {r['mean'][0]:9.1f} {r['mean'][1]:9.1f}")


if __name__ == "__main__":
    main()
