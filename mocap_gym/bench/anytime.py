"""Anytime logs: the best-so-far fitness after every evaluation of every frame, written in
IOHprofiler's format so that IOHanalyzer (and ``iohinspector``) load them.

**Input.** Per run an :class:`AnytimeRun`: its coordinates (algorithm, options, layout,
budget, sequence, seed, protocol) and one :class:`FrameTrace` per tracked frame, holding
``fitness`` (the fitness of each evaluation of the frame, in the order they were made) and
``error_mm`` (the paper's Eq. 20 error of each evaluated pose, NaN without ground truth), both
of shape ``(n_evaluations,)``. :func:`best_so_far` turns them into the best-so-far fitness and
the error of the best-so-far pose.

**Mapping onto IOHprofiler's terms** (what IOHanalyzer's fixed-budget and fixed-target views
group by):

=================  ==============================================================================
IOHprofiler        mocap_gym
=================  ==============================================================================
algorithm          the run's algorithm, with its options when not ``{}``, its budget per frame
                   and its protocol: ``"h-cmaes b500 paper"``. Budgets are kept apart because
                   budget-aware algorithms (APF's layers, the hierarchy's per-step split)
                   behave differently at the same evaluation count under another budget.
function           the sequence (``function_id`` = its 1-based rank among the sequences
                   written together, ``function_name`` = its name)
dimension          the layout's DOF (28, 39 or 51)
instance           the frame index (each frame is a new problem: new masks, new start pose)
run                one (seed, frame) of the algorithm: one optimisation of ``budget``
                   evaluations; IOHanalyzer pools the runs of every frame and seed of a
                   sequence and layout
raw_y              the best-so-far fitness of the frame (lower is better, ``maximization``
                   false)
error_mm           an extra column: the Eq. 20 error of the best-so-far pose, in mm
=================  ==============================================================================

**Files** (as ``ioh``'s Analyzer logger writes them, version 0.3.x/0.4.x)::

    ROOT/<algorithm>/IOHprofiler_f<id>_<sequence>.json      meta data: one scenario per DOF
    ROOT/<algorithm>/data_f<id>_<sequence>/IOHprofiler_f<id>_DIM<dof>.dat

A ``.dat`` file holds its runs one after the other, each starting with the header line
``evaluations raw_y error_mm`` and with a row at every evaluation that improved the frame's
best fitness, plus its last evaluation (the best-so-far is a step function: these rows give it
at every evaluation). The JSON lists the runs in the same order, with ``instance`` (the frame),
``evals`` (evaluations spent) and ``best`` (``evals``, ``y`` and an empty ``x``: the logs do not
keep poses); its ``experiment_attributes`` hold the run coordinates shared by the file.

:func:`write_ioh` writes a whole set of runs at once (a folder is rewritten, not appended to,
so that function ids stay consistent); :func:`read_ioh` reads such a folder back into one table
for the report's anytime figures (:func:`mocap_gym.bench.figures.fixed_budget`,
:func:`mocap_gym.bench.figures.ecdf_targets`).
"""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "ANYTIME_COLUMNS",
    "AnytimeRun",
    "FrameTrace",
    "best_so_far",
    "read_ioh",
    "write_ioh",
]

#: Columns of :func:`read_ioh`'s table.
ANYTIME_COLUMNS: tuple[str, ...] = (
    "algorithm",
    "sequence",
    "dimension",
    "instance",
    "run",
    "evaluations",
    "best_fitness",
    "error_mm",
)
_VERSION = "0.3.18"  # the ioh logger version whose JSON layout this writes (read by ioh >= 0.3)


@dataclass(frozen=True)
class FrameTrace:
    """Every evaluation of one frame.

    Attributes:
        frame: frame index (>= 0).
        fitness: ``(n,)`` fitness of each evaluation, in order (finite; lower is better).
        error_mm: ``(n,)`` Eq. 20 error of each evaluated pose in mm (>= 0, NaN: no ground
            truth).
    """

    frame: int
    fitness: np.ndarray
    error_mm: np.ndarray

    def __post_init__(self) -> None:
        if isinstance(self.frame, bool) or not isinstance(self.frame, int | np.integer):
            raise ValueError(f"frame must be an int >= 0, got {self.frame!r}")
        if self.frame < 0:
            raise ValueError(f"frame must be an int >= 0, got {self.frame}")
        fit = _real_vector(self.fitness, f"frame {self.frame}: fitness")
        err = _real_vector(self.error_mm, f"frame {self.frame}: error_mm")
        if fit.shape != err.shape:
            raise ValueError(
                f"frame {self.frame}: fitness and error_mm must have one value per evaluation, "
                f"got shapes {fit.shape} and {err.shape}"
            )
        if fit.size == 0:
            raise ValueError(f"frame {self.frame}: no evaluation (fitness is empty)")
        if not np.isfinite(fit).all():
            raise ValueError(
                f"frame {self.frame}: fitness must be finite, got {int((~np.isfinite(fit)).sum())} "
                "non-finite values"
            )
        if np.isinf(err).any() or (err < 0).any():
            raise ValueError(f"frame {self.frame}: error_mm must be >= 0 and finite, or NaN")
        object.__setattr__(self, "frame", int(self.frame))
        object.__setattr__(self, "fitness", fit)
        object.__setattr__(self, "error_mm", err)


def _real_vector(values: Any, what: str) -> np.ndarray:
    arr = np.asarray(values)
    if arr.dtype.kind not in "iuf" or arr.ndim != 1:
        raise ValueError(
            f"{what} must be a 1-D array of real numbers, got dtype {arr.dtype}, shape {arr.shape}"
        )
    return arr.astype(np.float64)


@dataclass(frozen=True)
class AnytimeRun:
    """One run's anytime trace: its coordinates and one :class:`FrameTrace` per frame.

    ``layout`` is the DOF count as text ("28", "39", "51"); ``options`` the optimizer options
    as JSON; ``protocol`` the tracking protocol's name.
    """

    algorithm: str
    layout: str
    budget: int
    sequence: str
    seed: int
    traces: tuple[FrameTrace, ...]
    protocol: str = "paper"
    options: str = "{}"
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("algorithm", "layout", "sequence", "protocol", "options"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise ValueError(f"{name} must be a non-empty str, got {value!r}")
        if not self.layout.isdigit():
            raise ValueError(f"layout must be a DOF count such as '39', got {self.layout!r}")
        for name, low in (("budget", 1), ("seed", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
                raise ValueError(f"{name} must be an int >= {low}, got {value!r}")
        traces = tuple(self.traces)
        if not traces or not all(isinstance(t, FrameTrace) for t in traces):
            raise ValueError("traces must be a non-empty sequence of FrameTrace")
        frames = [t.frame for t in traces]
        if len(set(frames)) != len(frames):
            raise ValueError(f"a frame appears twice in the traces: {frames}")
        over = [t.frame for t in traces if t.fitness.size > self.budget]
        if over:
            raise ValueError(f"frames {over} hold more evaluations than the budget {self.budget}")
        object.__setattr__(self, "traces", traces)

    @property
    def label(self) -> str:
        """The IOHprofiler algorithm name, e.g. ``"h-cmaes b500 paper"``."""
        opts = "" if self.options == "{}" else self.options
        return f"{self.algorithm}{opts} b{self.budget} {self.protocol}"


def best_so_far(fitness: np.ndarray, error_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best-so-far fitness and the error of the best-so-far pose after each evaluation.

    Args:
        fitness: ``(n,)`` fitness of each evaluation, in order (finite).
        error_mm: ``(n,)`` error of each evaluated pose, mm.

    Returns:
        ``(best, error)``, both ``(n,)``: ``best[i] = min(fitness[:i+1])``, ``error[i]`` the
        error of the first evaluation that reached ``best[i]`` (a tie does not replace it).
    """
    fit = np.asarray(fitness, dtype=np.float64)
    err = np.asarray(error_mm, dtype=np.float64)
    best = np.minimum.accumulate(fit)
    previous = np.concatenate(([np.inf], best[:-1]))
    improved = fit < previous
    at = np.maximum.accumulate(np.where(improved, np.arange(fit.size), 0))
    return best, err[at]


def _logged_rows(trace: FrameTrace) -> np.ndarray:
    """``(m, 3)`` rows (evaluation 1-based, best fitness, error of the best pose): every
    improvement and the last evaluation."""
    best, err = best_so_far(trace.fitness, trace.error_mm)
    improved = np.concatenate(([True], best[1:] < best[:-1]))
    improved[-1] = True
    idx = np.flatnonzero(improved)
    return np.column_stack([idx + 1.0, best[idx], err[idx]])


def _safe(name: str) -> str:
    """A file-name-safe version of ``name`` (letters, digits, ``.-_+@`` kept)."""
    return re.sub(r"[^A-Za-z0-9.\-_+@]+", "_", name).strip("_") or "x"


def write_ioh(runs: Iterable[AnytimeRun], root: str | Path) -> Path:
    """Write ``runs`` as IOHprofiler logs under ``root`` (see the module docstring).

    ``root`` is replaced when it holds logs written here before (a folder holding anything
    else is refused).

    Returns:
        ``root``.

    Raises:
        ValueError: no run; a run that is not an :class:`AnytimeRun`; two runs with the same
            (algorithm label, sequence, layout, seed); ``root`` is a file or a foreign folder.
    """
    runs = list(runs)
    if not runs or not all(isinstance(r, AnytimeRun) for r in runs):
        raise ValueError("write_ioh needs a non-empty sequence of AnytimeRun")
    keys = [(r.label, r.sequence, r.layout, r.seed) for r in runs]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise ValueError(f"two runs share (algorithm, sequence, layout, seed) = {dup}")
    root = Path(root)
    _prepare_root(root)
    fids = {seq: i for i, seq in enumerate(sorted({r.sequence for r in runs}), 1)}
    groups: dict[tuple[str, str], list[AnytimeRun]] = {}
    for r in runs:
        groups.setdefault((r.label, r.sequence), []).append(r)
    for (label, seq), members in sorted(groups.items()):
        _write_function(root / _safe(label), label, seq, fids[seq], members)
    (root / _MARKER).write_text("mocap_gym anytime logs (IOHprofiler format)\n", encoding="utf-8")
    return root


_MARKER = ".mocap_gym_anytime"


def _prepare_root(root: Path) -> None:
    if root.exists() and not root.is_dir():
        raise ValueError(f"{str(root)!r} is a file, not a folder for anytime logs")
    if root.is_dir() and any(root.iterdir()):
        if not (root / _MARKER).is_file():
            raise ValueError(
                f"{str(root)!r} is not empty and holds no anytime logs written here; give a new "
                "or empty folder"
            )
        shutil.rmtree(root)
    root.mkdir(parents=True, exist_ok=True)


def _write_function(
    folder: Path, label: str, sequence: str, fid: int, runs: list[AnytimeRun]
) -> None:
    """One JSON (one scenario per DOF) and its .dat files for one algorithm and sequence."""
    name = _safe(sequence)
    data_dir = folder / f"data_f{fid}_{name}"
    data_dir.mkdir(parents=True, exist_ok=True)
    scenarios = []
    for dof in sorted({int(r.layout) for r in runs}):
        members = sorted((r for r in runs if int(r.layout) == dof), key=lambda r: r.seed)
        dat = data_dir / f"IOHprofiler_f{fid}_DIM{dof}.dat"
        records, blocks = [], []
        for r in members:
            for t in sorted(r.traces, key=lambda t: t.frame):
                rows = _logged_rows(t)
                blocks.append("evaluations raw_y error_mm\n")
                blocks.append("".join(f"{int(e)} {y:.10g} {m:.10g}\n" for e, y, m in rows.tolist()))
                best = int(np.argmin(t.fitness))
                records.append(
                    {
                        "instance": t.frame,
                        "evals": int(t.fitness.size),
                        "best": {"evals": best + 1, "y": float(t.fitness[best]), "x": []},
                        "seed": r.seed,
                    }
                )
        dat.write_text("".join(blocks), encoding="utf-8")
        scenarios.append({"dimension": dof, "path": f"{data_dir.name}/{dat.name}", "runs": records})
    first = runs[0]
    meta = {
        "version": _VERSION,
        "suite": "mocap_gym",
        "function_id": fid,
        "function_name": sequence,
        "maximization": False,
        "algorithm": {
            "name": label,
            "info": f"mocap_gym tracking: {first.algorithm} options {first.options}, "
            f"budget {first.budget} per frame, protocol {first.protocol}",
        },
        "experiment_attributes": [
            {"budget": str(first.budget)},
            {"protocol": first.protocol},
            {"optimizer": first.algorithm},
        ],
        "attributes": ["evaluations", "raw_y", "error_mm"],
        "scenarios": scenarios,
    }
    path = folder / f"IOHprofiler_f{fid}_{name}.json"
    path.write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")


def read_ioh(root: str | Path) -> pd.DataFrame:
    """The logs under ``root`` written by :func:`write_ioh`, one row per logged evaluation.

    Columns :data:`ANYTIME_COLUMNS`: ``algorithm`` (the IOHprofiler algorithm name),
    ``sequence``, ``dimension`` (DOF), ``instance`` (frame), ``run`` (1-based position in its
    ``.dat`` file), ``evaluations`` (1-based), ``best_fitness`` and ``error_mm`` (of the
    best-so-far pose). Also carries ``seed`` and ``budget`` per run.

    Raises:
        ValueError: ``root`` holds no such logs, or a file is malformed.
    """
    root = Path(root)
    metas = sorted(root.glob("*/IOHprofiler_f*.json"))
    if not metas:
        raise ValueError(f"{str(root)!r} holds no IOHprofiler logs (*/IOHprofiler_f*.json)")
    parts = []
    for path in metas:
        try:
            meta = json.loads(path.read_text(encoding="utf-8"))
            budget = int(dict(_pairs(meta.get("experiment_attributes", []))).get("budget", 0))
            for scen in meta["scenarios"]:
                blocks = _read_dat(path.parent / scen["path"])
                if len(blocks) != len(scen["runs"]):
                    raise ValueError(
                        f"{len(blocks)} runs in {scen['path']}, {len(scen['runs'])} in the JSON"
                    )
                for i, (run, rows) in enumerate(zip(scen["runs"], blocks, strict=True), 1):
                    parts.append(
                        pd.DataFrame(
                            {
                                "algorithm": meta["algorithm"]["name"],
                                "sequence": meta["function_name"],
                                "dimension": int(scen["dimension"]),
                                "instance": int(run["instance"]),
                                "run": i,
                                "evaluations": rows[:, 0].astype(np.int64),
                                "best_fitness": rows[:, 1],
                                "error_mm": rows[:, 2],
                                "seed": int(run.get("seed", -1)),
                                "budget": budget,
                            }
                        )
                    )
        except (OSError, KeyError, TypeError, ValueError, json.JSONDecodeError) as e:
            raise ValueError(f"{path} is not an anytime log written by mocap_gym ({e})") from e
    return pd.concat(parts, ignore_index=True)


def _pairs(attrs: Sequence[Mapping[str, Any]]) -> list[tuple[str, Any]]:
    return [next(iter(a.items())) for a in attrs if isinstance(a, Mapping) and a]


def _read_dat(path: Path) -> list[np.ndarray]:
    """The runs of a ``.dat`` file: one ``(m, 3)`` array per header-led block."""
    blocks: list[list[list[float]]] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("evaluations"):
            blocks.append([])
        elif line.strip():
            if not blocks:
                raise ValueError(f"{path.name}: data before the first header line")
            blocks[-1].append([float(v) for v in line.split()])
    return [np.asarray(b, dtype=np.float64).reshape(-1, 3) for b in blocks]
