"""Learn a CMA-ES step-size policy on training sequences; test it on held-out ones.

Dynamic algorithm configuration on ``mocap_gym/Control-v0``: before every CMA-ES generation a
linear policy ``a = tanh(w · features + b)`` sets the step-size factor ``σ ← σ · 2^a``. The
policy's 11 parameters are learnt *with the zoo itself* (CMA-ES over policy parameters),
minimising the mean final silhouette fitness over frames of the training sequences. It is then
evaluated on held-out sequences against CMA-ES's own default step-size adaptation (the action
0, which leaves σ to CSA), on both the fitness it was trained on and the marker error in mm it
never saw, with a Wilcoxon signed-rank test from the bench's statistics.

    python examples/learn_step_size.py                       # about 2 minutes (117 s measured)
    python examples/learn_step_size.py --generations 2 --popsize 4 --frames 2 --seeds 2  # smoke
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import pandas as pd

import optimizers
from mocap_gym.bench.findings import Pair, wilcoxon_pairs
from mocap_gym.datasets.suites import get_sequence
from mocap_gym.envs.control_env import FEATURES, ControlEnv

TRAIN = ("S1_walking", "S2_gesturing", "S3_boxing")
TEST = ("S2_walking", "S3_walking", "S1_gesturing", "S3_gesturing", "S1_boxing", "S2_boxing")


def policy_action(params: np.ndarray | None, obs: np.ndarray) -> np.ndarray:
    if params is None:  # the default schedule: leave σ to CMA-ES
        return np.zeros(1)
    return np.tanh(np.array([params[:-1] @ obs + params[-1]]))


def run_frame(env: ControlEnv, params, frame: int, seed: int) -> tuple[float, float]:
    """One frame from the true previous pose (independent instances); (fitness, error mm)."""
    seq = env.sequence_problem.sequence
    start = seq.initial_pose if frame == 0 else seq.poses[frame - 1]
    obs, _ = env.reset(seed=seed, options={"frame": frame, "start_pose": start})
    truncated = False
    while not truncated:
        obs, _, _, truncated, info = env.step(policy_action(params, obs))
    return info["frame_fitness"], info["error_mm"]


def evaluate(envs, params, frames: int, seeds: list[int]) -> pd.DataFrame:
    rows = []
    for env in envs:
        n = min(frames, len(env.sequence_problem.sequence))
        for seed in seeds:
            for t in range(n):
                f, e = run_frame(env, params, t, seed=1000 * seed + t)
                rows.append(
                    {
                        "sequence": env.sequence_problem.sequence.name,
                        "seed": seed,
                        "frame": t,
                        "fitness": f,
                        "error_mm": e,
                    }
                )
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="builtin-small")
    parser.add_argument("--budget", type=int, default=300, help="evaluations per frame")
    parser.add_argument("--frames", type=int, default=4, help="frames per sequence")
    parser.add_argument("--generations", type=int, default=8, help="policy-search generations")
    parser.add_argument("--popsize", type=int, default=8, help="policy-search population")
    parser.add_argument("--seeds", type=int, default=3, help="evaluation seeds")
    parser.add_argument("--json", default=None, help="write the results here")
    args = parser.parse_args(argv)

    def make(names):
        return [
            ControlEnv(get_sequence(f"{args.suite}/{n}"), optimizer="cmaes", budget=args.budget)
            for n in names
        ]

    train, test = make(TRAIN), make(TEST)
    dim = len(FEATURES) + 1
    search = optimizers.make(
        "cmaes",
        dim=dim,
        budget=args.generations * args.popsize,
        rng=0,
        popsize=args.popsize,
        sigma0=0.3,
    )
    t0 = time.perf_counter()
    while not search.stop():
        cand = search.ask()
        # the objective: mean final fitness over the training frames (train seed 0)
        losses = np.array(
            [evaluate(train, 2.0 * p, args.frames, [0])["fitness"].mean() for p in cand]
        )
        search.tell(cand, losses)
        print(
            f"policy search: {search.evaluations:3d} policies, best train fitness "
            f"{search.result.fbest:.4f} ({time.perf_counter() - t0:.0f} s)"
        )
    learnt = 2.0 * search.recommend()

    seeds = list(range(1, args.seeds + 1))
    results = pd.concat(
        [
            evaluate(test, None, args.frames, seeds).assign(algorithm="cmaes"),
            evaluate(test, learnt, args.frames, seeds).assign(algorithm="cmaes+policy"),
        ]
    )
    table = results.groupby("algorithm")[["fitness", "error_mm"]].mean()
    print("\nheld-out sequences, mean over frames and seeds:\n" + table.to_string())

    schema = results.assign(
        options="{}",
        layout="39",
        budget=args.budget,
        evaluations=args.budget,
        wall_s=0.0,
        status="ok",
        traceback="",
        run_id=lambda d: d["algorithm"] + d["sequence"] + d["seed"].astype(str),
    )
    pair = [Pair("treatment", "cmaes+policy", "cmaes")]
    tests = {
        "error_mm": wilcoxon_pairs(schema, pair).iloc[0],
        "fitness": wilcoxon_pairs(schema.assign(error_mm=schema["fitness"]), pair).iloc[0],
    }
    for what, row in tests.items():
        print(f"Wilcoxon on {what}: n={row['n']}, p={row['p_value']:.3g}, better: {row['better']}")
    out = {
        "policy": learnt.tolist(),
        "table": table.reset_index().to_dict("records"),
        "wilcoxon": {
            k: {"p_value": float(v["p_value"]), "better": str(v["better"]), "n": int(v["n"])}
            for k, v in tests.items()
        },
    }
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


if __name__ == "__main__":
    main()
