"""The report's figures (PNG, matplotlib's Agg backend): each function draws one figure from
the tables of :mod:`mocap_gym.bench.aggregate` and returns the path it wrote.

* :func:`boxplots`: the paper's Fig. 7, error per frame per sequence and algorithm;
* :func:`error_along_sequence`: mean error over seeds along the frames;
* :func:`tradeoff`: mean run error against budget or wall time;
* :func:`fixed_budget` and :func:`ecdf_targets`: anytime behaviour within a frame, from the
  IOHprofiler logs of :mod:`mocap_gym.bench.anytime` (the table of
  :func:`~mocap_gym.bench.anytime.read_ioh`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

__all__ = ["boxplots", "ecdf_targets", "error_along_sequence", "fixed_budget", "tradeoff"]

_LINESTYLES = ("-", "--", ":", "-.")


def _grid(n: int, width: float = 4.2, height: float = 3.4) -> tuple[plt.Figure, np.ndarray]:
    ncols = min(3, max(n, 1))
    nrows = math.ceil(max(n, 1) / ncols)
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(width * ncols, height * nrows),
        squeeze=False,
        sharey=True,
        layout="constrained",
    )
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()


def _colors(treatments: Sequence[str]) -> dict[str, tuple[float, ...]]:
    cmap = plt.get_cmap("tab10" if len(treatments) <= 10 else "tab20")
    return {t: cmap(i % cmap.N) for i, t in enumerate(treatments)}


def _legend_outside(fig: plt.Figure, axes: np.ndarray) -> None:
    """One legend for the figure, right of the subplots (labels deduplicated)."""
    seen: dict[str, object] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="outside right upper", fontsize=8)


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def boxplots(frames: pd.DataFrame, budget: int, treatments: list[str], path: Path) -> Path:
    """Paper Fig. 7: one subplot per sequence, a box per treatment and layout over all valid
    frames of all seeds at one budget (fliers hidden: there can be millions of frames)."""
    sub = frames[(frames["budget"] == budget) & frames["error_mm"].notna()]
    seqs = sorted(sub["sequence"].unique())
    layouts = sorted(sub["layout"].unique())
    fig, axes = _grid(len(seqs), width=max(4.2, 0.45 * len(treatments) * len(layouts) + 1.5))
    width = 0.8 / max(len(layouts), 1)
    shades = {lay: 0.45 + 0.55 * i / max(len(layouts) - 1, 1) for i, lay in enumerate(layouts)}
    colors = _colors(treatments)
    for ax, seq in zip(axes, seqs, strict=False):
        s = sub[sub["sequence"] == seq]
        for j, lay in enumerate(layouts):
            data, pos, cols = [], [], []
            for i, t in enumerate(treatments):
                e = s.loc[(s["treatment"] == t) & (s["layout"] == lay), "error_mm"].to_numpy()
                if e.size:
                    data.append(e)
                    pos.append(i + (j - (len(layouts) - 1) / 2) * width)
                    cols.append(colors[t])
            if not data:
                continue
            bp = ax.boxplot(
                data, positions=pos, widths=width * 0.9, patch_artist=True, showfliers=False
            )
            for patch, c in zip(bp["boxes"], cols, strict=True):
                patch.set_facecolor((*c[:3], shades[lay]))
                patch.set_hatch("" if j == 0 else "//" * j)
            for med in bp["medians"]:
                med.set_color("black")
        ax.set_title(seq)
        ax.set_xticks(range(len(treatments)))
        ax.set_xticklabels(treatments, rotation=45, ha="right")
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("error per frame (mm)")
    if len(layouts) > 1:
        handles = [
            plt.Rectangle(
                (0, 0),
                1,
                1,
                facecolor=(0.5, 0.5, 0.5, shades[lay]),
                hatch="" if j == 0 else "//" * j,
            )
            for j, lay in enumerate(layouts)
        ]
        axes[0].legend(handles, [f"{lay} DOF" for lay in layouts], fontsize=8)
    fig.suptitle(f"Error per frame, {budget} evaluations per frame")
    return _save(fig, path)


def error_along_sequence(
    frames: pd.DataFrame,
    budget: int,
    treatments: list[str],
    path: Path,
    references: pd.DataFrame | None = None,
) -> Path:
    """Mean error over seeds per frame, one subplot per sequence, one line per treatment
    (colour) and layout (line style), at one budget; with ``references``, the error of holding
    the start pose as a dotted black line (the y axis stays scaled to the trackers)."""
    sub = frames[frames["budget"] == budget]
    seqs = sorted(sub["sequence"].unique())
    layouts = sorted(sub["layout"].unique())
    mean = sub.groupby(["sequence", "treatment", "layout", "frame"])["error_mm"].mean()
    colors = _colors(treatments)
    fig, axes = _grid(len(seqs), width=5.0)
    for ax, seq in zip(axes, seqs, strict=False):
        for t in treatments:
            for j, lay in enumerate(layouts):
                key = (seq, t, lay)
                if key not in mean.index.droplevel("frame"):
                    continue
                y = mean.loc[key]
                label = t if len(layouts) == 1 else f"{t} ({lay})"
                ax.plot(
                    y.index,
                    y.to_numpy(),
                    color=colors[t],
                    ls=_LINESTYLES[j % len(_LINESTYLES)],
                    lw=1.2,
                    label=label,
                )
        ax.set_title(seq)
        ax.set_xlabel("frame")
        ax.grid(alpha=0.3)
    if references is not None and len(seqs):
        top = float(np.nanmax(mean.to_numpy())) if len(mean) else 1.0
        hold = references.drop_duplicates(["sequence", "frame"]).set_index(["sequence", "frame"])
        for ax, seq in zip(axes, seqs, strict=False):
            if seq in hold.index.get_level_values(0):
                h = hold.loc[seq]["hold_error_mm"]
                h = h[h.index.isin(sub.loc[sub["sequence"] == seq, "frame"])]
                ax.plot(
                    h.index, h.to_numpy(), color="k", ls=":", lw=1.0, label="hold (no tracking)"
                )
        axes[0].set_ylim(0.0, 1.05 * top if np.isfinite(top) and top > 0 else None)
    axes[0].set_ylabel("mean error over seeds (mm)")
    _legend_outside(fig, axes)
    fig.suptitle(f"Error along the sequence, {budget} evaluations per frame")
    return _save(fig, path)


def tradeoff(runs: pd.DataFrame, treatments: list[str], x: str, path: Path) -> Path:
    """Mean run error against ``x`` ("budget" or "wall_s"), one subplot per layout, one line
    per treatment through its budgets."""
    layouts = sorted(runs["layout"].unique())
    agg = (
        runs.groupby(["layout", "treatment", "budget"])
        .agg(error_mm=("error_mm", "mean"), wall_s=("wall_s", "mean"))
        .reset_index()
    )
    colors = _colors(treatments)
    fig, axes = _grid(len(layouts), width=5.0, height=3.8)
    for ax, lay in zip(axes, layouts, strict=False):
        for t in treatments:
            s = agg[(agg["layout"] == lay) & (agg["treatment"] == t)].sort_values("budget")
            if s.empty:
                continue
            ax.plot(s[x], s["error_mm"], marker="o", color=colors[t], label=t)
        ax.set_title(f"{lay} DOF")
        if x == "budget":
            ax.set_xlabel("evaluations per frame")
            budgets = sorted(agg["budget"].unique())
            ax.set_xticks(budgets)
        else:
            ax.set_xlabel("mean wall time per frame (s)")
        if agg[x].gt(0).all() and agg[x].nunique() > 1:
            ax.set_xscale("log")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("mean run error (mm)")
    _legend_outside(fig, axes)
    what = "budget" if x == "budget" else "wall time"
    fig.suptitle(f"Error against {what} (precision/speed trade-off)")
    return _save(fig, path)


# --------------------------------------------------------------------------------------------
# Anytime figures, from the IOHprofiler logs (mocap_gym.bench.anytime.read_ioh)
# --------------------------------------------------------------------------------------------
def _anytime_grid(curves: pd.DataFrame, points: int = 60) -> np.ndarray:
    """Evaluation counts to sample the step functions at: log-spaced from 1 to the largest."""
    top = int(curves["evaluations"].max())
    return np.unique(np.geomspace(1, max(top, 1), points).round().astype(np.int64))


def _runs_on_grid(curves: pd.DataFrame, grid: np.ndarray, column: str) -> np.ndarray:
    """``(n_runs, len(grid))``: each run's ``column`` at each evaluation count (the last
    logged row at or before it; NaN past the run's end or before its first row)."""
    out = []
    for _, run in curves.groupby(["sequence", "dimension", "run"], sort=False):
        e = run["evaluations"].to_numpy()
        v = run[column].to_numpy(dtype=np.float64)
        at = np.searchsorted(e, grid, side="right") - 1
        row = np.where(at >= 0, v[np.clip(at, 0, None)], np.nan)
        row[grid > e[-1]] = np.nan  # past the run's budget
        out.append(row)
    return np.vstack(out) if out else np.empty((0, grid.size))


def _anytime_panels(curves: pd.DataFrame, draw) -> tuple[plt.Figure, np.ndarray]:
    """One subplot per DOF (log evaluations on x); per algorithm present there,
    ``draw(ax, grid, values, color, label)`` with ``values`` (runs, grid points) the error (mm)
    of each run's best-so-far pose on the evaluation ``grid``."""
    dims = sorted(curves["dimension"].unique())
    algorithms = sorted(curves["algorithm"].unique())
    colors = _colors(algorithms)
    grid = _anytime_grid(curves)
    fig, axes = _grid(len(dims), width=5.0, height=3.8)
    for ax, dim in zip(axes, dims, strict=False):
        for alg in algorithms:
            sub = curves[(curves["dimension"] == dim) & (curves["algorithm"] == alg)]
            if not sub.empty:
                draw(ax, grid, _runs_on_grid(sub, grid, "error_mm"), colors[alg], alg)
        ax.set_xscale("log")
        ax.set_title(f"{dim} DOF")
        ax.set_xlabel("evaluations in the frame")
        ax.grid(alpha=0.3)
    return fig, axes


def fixed_budget(curves: pd.DataFrame, path: Path) -> Path:
    """Fixed-budget view: the error of the best-so-far pose (mm) against evaluations spent
    within the frame, median over every run (frame × seed × sequence) with the interquartile
    band; one subplot per DOF, one line per algorithm (IOHprofiler name)."""

    def draw(ax, grid, values, color, label):
        keep = np.isfinite(values).any(axis=0)
        if keep.any():
            q = np.nanpercentile(values[:, keep], [25, 50, 75], axis=0)
            ax.plot(grid[keep], q[1], color=color, lw=1.3, label=label)
            ax.fill_between(grid[keep], q[0], q[2], color=color, alpha=0.15, lw=0)

    fig, axes = _anytime_panels(curves, draw)
    axes[0].set_ylabel("error of the best-so-far pose (mm)")
    _legend_outside(fig, axes)
    fig.suptitle("Fixed budget: median error (band: interquartile) over frames, seeds, sequences")
    return _save(fig, path)


def ecdf_targets(
    curves: pd.DataFrame, path: Path, targets_mm: Sequence[float] = (25, 50, 75, 100, 150, 200)
) -> Path:
    """Fixed-target ECDF: the share of (run, target) pairs whose best-so-far pose has come
    within the target error (mm) by each evaluation count (a target once reached counts as
    reached); one subplot per DOF, one line per algorithm. Runs without ground truth (every
    error NaN) are left out."""
    targets = np.asarray(targets_mm, dtype=np.float64)
    if targets.ndim != 1 or targets.size == 0 or not np.isfinite(targets).all():
        raise ValueError(f"targets_mm must be finite numbers in mm, got {targets_mm!r}")

    def draw(ax, grid, values, color, label):
        values = values[np.isfinite(values).any(axis=1)]
        if values.size:
            ever = np.fmin.accumulate(np.where(np.isnan(values), np.inf, values), axis=1)
            share = (ever[:, None, :] <= targets[None, :, None]).mean(axis=(0, 1))
            ax.step(grid, share, where="post", color=color, lw=1.3, label=label)

    fig, axes = _anytime_panels(curves, draw)
    for ax in axes:
        ax.set_ylim(-0.02, 1.02)
    axes[0].set_ylabel("share of (run, target) pairs reached")
    _legend_outside(fig, axes)
    listed = ", ".join(f"{t:g}" for t in targets)
    fig.suptitle(f"Fixed target ECDF, error targets {listed} mm")
    return _save(fig, path)
