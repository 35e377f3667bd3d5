"""Synthetic benchmark results with planted effects, for the tests of the bench statistics and
report (not package code: real results come from ``python -m mocap_gym.bench run``)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from mocap_gym.bench.grid import Grid
from mocap_gym.bench.results_folder import write_run
from mocap_gym.bench.run_spec import FORMAT_VERSION
from mocap_gym.bench.schema import REQUIRED_COLUMNS

#: Default per-algorithm mean error (mm) of :func:`synthetic_results`: the paper's ordering
#: (EAs beat their PF counterpart, hierarchical beats holistic).
SYNTHETIC_MEANS: Mapping[str, float] = {
    "apf": 120.0,
    "psapf": 105.0,
    "cmaes": 95.0,
    "h-cmaes": 80.0,
    "de": 100.0,
    "h-de": 85.0,
    "pso": 98.0,
    "h-pso": 83.0,
}


def synthetic_results(
    *,
    algorithms: Mapping[str, float] | None = None,
    layouts: Sequence[str] = ("28", "39"),
    budgets: Sequence[int] = (500, 1500),
    sequences: Sequence[str] = ("S1_walking", "S2_boxing"),
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    n_frames: int = 12,
    layout_effect_mm: Mapping[str, float] | None = None,
    budget_effect_mm: float = -8.0,
    noise_mm: float = 3.0,
    n_failed: int = 1,
    nan_every: int = 5,
    rng_seed: int = 0,
) -> pd.DataFrame:
    """A results frame in the benchmark schema with planted effects.

    Frame error (mm) = algorithm mean + layout effect + budget effect · log2(budget / 500)
    + a per-(sequence, seed) difficulty shared by all algorithms (so pairing matters)
    + a slow trend along the frames + Gaussian noise (``noise_mm``). Every ``nan_every``-th
    frame has NaN error (no ground truth); 0 disables. The first ``n_failed`` runs (in grid
    order) are recorded as failed, with a traceback.

    Args:
        algorithms: name -> mean error in mm (default :data:`SYNTHETIC_MEANS`).
        layout_effect_mm: layout -> additive error in mm (default: "39" is 10 mm better
            than "28").
        rng_seed: seed of the ``numpy.random.Generator`` that draws all the noise.
    """
    rng = np.random.default_rng(rng_seed)
    algos = dict(SYNTHETIC_MEANS if algorithms is None else algorithms)
    lay = (
        {"28": 0.0, "39": -10.0, "51": -5.0} if layout_effect_mm is None else dict(layout_effect_mm)
    )
    difficulty = {(s, sd): float(rng.normal(0.0, 15.0)) for s in sequences for sd in seeds}
    frames = np.arange(n_frames)
    trend = 10.0 * np.sin(frames / max(n_frames, 1) * np.pi)
    ok_parts: list[dict[str, np.ndarray]] = []
    failed_rows: list[dict[str, object]] = []
    i_run = 0
    for alg, mean in algos.items():
        options = json.dumps({"name": alg})
        for layout in layouts:
            for budget in budgets:
                for seq in sequences:
                    for seed in seeds:
                        run_id = f"{alg}-{layout}-{budget}-{seq}-{seed}"
                        base = {
                            "algorithm": alg,
                            "options": options,
                            "layout": str(layout),
                            "budget": int(budget),
                            "sequence": seq,
                            "seed": int(seed),
                            "run_id": run_id,
                        }
                        i_run += 1
                        if i_run <= n_failed:
                            tb = (
                                "Traceback (most recent call last):\n"
                                '  File "runner.py", line 1, in run\n'
                                f"RuntimeError: synthetic failure of {run_id}"
                            )
                            failed_rows.append(
                                {
                                    **base,
                                    "frame": -1,
                                    "error_mm": np.nan,
                                    "fitness": np.nan,
                                    "evaluations": 0,
                                    "wall_s": np.nan,
                                    "status": "failed",
                                    "traceback": tb,
                                }
                            )
                            continue
                        err = (
                            mean
                            + lay.get(str(layout), 0.0)
                            + budget_effect_mm * np.log2(budget / 500.0)
                            + difficulty[(seq, seed)]
                            + trend
                            + rng.normal(0.0, noise_mm, n_frames)
                        )
                        err = np.maximum(err, 1.0)
                        if nan_every:
                            err[frames % nan_every == nan_every - 1] = np.nan
                        wall = budget * 2.0e-4 * (1.0 + 0.1 * rng.random(n_frames))
                        part = {k: np.repeat(np.asarray(v), n_frames) for k, v in base.items()}
                        part.update(
                            frame=frames,
                            error_mm=err,
                            fitness=np.nan_to_num(err, nan=50.0) / 100.0,
                            evaluations=np.full(n_frames, int(budget)),
                            wall_s=wall,
                            status=np.repeat("ok", n_frames),
                            traceback=np.repeat("", n_frames),
                        )
                        ok_parts.append(part)
    cols = [*REQUIRED_COLUMNS, "traceback"]
    data = {c: np.concatenate([p[c] for p in ok_parts]) for c in cols} if ok_parts else {}
    out = pd.DataFrame(data, columns=cols)
    if failed_rows:
        out = pd.concat([pd.DataFrame(failed_rows, columns=cols), out], ignore_index=True)
    return out


def results_folder(tmp_path: Path, df: pd.DataFrame) -> Path:
    """A results folder holding ``df``'s runs, one file each, as `bench run` writes them."""
    out = tmp_path / "res"
    (out / "runs").mkdir(parents=True)
    grid = Grid(
        algorithms=sorted(df["algorithm"].unique()),
        layouts=sorted(df["layout"].astype(str).unique()),
        budgets=sorted(int(b) for b in df["budget"].unique()),
        sequences=sorted(df["sequence"].unique()),
        seeds=sorted(int(s) for s in df["seed"].unique()),
        name="synthetic",
    )
    meta = {
        "format": "mocap_gym.bench results",
        "version": FORMAT_VERSION,
        "context": grid.context(),
        "grid": grid.to_dict(),
    }
    (out / "grid.json").write_text(json.dumps(meta), encoding="utf-8")
    for rid, part in df.groupby("run_id"):
        write_run(out, str(rid), part.reset_index(drop=True))
    return out
