"""The report's sections on the references of a grid (:mod:`mocap_gym.bench.reference`): the
reference floors (not tracking, the fitness of the true pose) and the quality of the masks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from mocap_gym.bench.aggregate import order_algorithms
from mocap_gym.bench.markdown import markdown_table

__all__ = [
    "SHOWN_RATIO",
    "mask_quality_section",
    "reference_section",
    "tracked_references",
    "tracking_shown_section",
    "tracking_shown_table",
]

#: A sequence *shows tracking* when its best tracker's mean error is at most this share of
#: holding the start pose still.
SHOWN_RATIO = 0.5


def tracked_references(frames: pd.DataFrame, refs: pd.DataFrame) -> pd.DataFrame:
    """The reference rows of the (sequence, layout, frame) triples the runs tracked."""
    from mocap_gym.bench.reference import align_references

    refs, keys = align_references(frames, refs)
    return refs.merge(frames[keys].drop_duplicates(), on=keys, how="inner")


def reference_section(frames: pd.DataFrame, refs: pd.DataFrame, tables: Path) -> list[str]:
    """The "Reference floors" section (see :mod:`mocap_gym.bench.reference`)."""
    from mocap_gym.bench.reference import compare_with_references

    md = ["## Reference floors: not tracking, and the fitness of the true pose", ""]
    refs.to_csv(tables / "references.csv", index=False)
    if frames.empty:
        return [*md, "_No valid frame to compare._", ""]
    tracked = tracked_references(frames, refs)
    by = ["layout", "sequence", *_protocol_key(tracked)]
    agg = {
        "frames": ("frame", "size"),
        "hold_error_mm": ("hold_error_mm", "mean"),
        "truth_error_mm": ("truth_error_mm", "mean"),
        "hold_fitness": ("hold_fitness", "mean"),
        "truth_fitness": ("truth_fitness", "mean"),
    }
    agg = {k: v for k, v in agg.items() if v[0] in tracked.columns}
    per_seq = tracked.groupby(by).agg(**agg).reset_index()
    if "optimum_error_mm" in tracked.columns:
        per_seq = per_seq.merge(_optimum_floors(tracked, by), on=by, how="left")
    per_seq.to_csv(tables / "reference_floors.csv", index=False)
    comp = compare_with_references(frames, refs)
    comp.to_csv(tables / "reference_comparison.csv", index=False)
    by_seq = ("treatment", "layout", "budget", "sequence")
    compare_with_references(frames, refs, by=by_seq).to_csv(
        tables / "reference_comparison_by_sequence.csv", index=False
    )
    md += [
        "Per sequence, over the tracked frames: **hold** = holding the runs' start pose on "
        "every frame (no tracking at all); **truth** = the true pose as the runs can reach it (the "
        "layout's DOF true, the others held at the start pose as every run holds them), "
        "scored by the same fitness (backend, resolution, tracking model) as the runs; "
        "**optimum** = the best pose of a long search started at that truth "
        "(`mocap_gym.tracking.optimum`, on `optimum_frames` of the frames): the pose the "
        "fitness prefers near the truth, whose error no number of evaluations removes. "
        "The `optimum_*` columns are means over those frames only, the truth's and holding "
        "still's among them (`optimum_truth_fitness`, `optimum_hold_error_mm`), so that the "
        "optimum is read against the truth on the same frames. "
        "Errors in mm (Eq. 20), fitness as Eq. 5 (lower is better).",
        "",
        markdown_table(per_seq),
        "Per algorithm: *beats hold* = share of frames whose error is below the hold error; "
        "*fitness gap* = mean(fitness of the estimate − fitness of the truth); *fits ≥ truth* = "
        "share of frames whose estimate fits the masks at least as well as the true pose, and "
        "*error there* their mean error. A negative gap or a large *fits ≥ truth* share with a "
        "large error there means the error comes from the fitness (mask noise, the model's "
        "shape), not from the search: more evaluations would not remove it. Per sequence: "
        "`tables/reference_comparison_by_sequence.csv`.",
        "",
    ]
    if comp.empty:
        return [*md, "_No frame of the results matches the references._", ""]
    comp = comp.rename(
        columns={
            "mean_hold_error_mm": "hold_error_mm",
            "beats_hold": "beats hold",
            "mean_fitness_gap": "fitness gap",
            "fits_as_well_as_truth": "fits ≥ truth",
            "error_when_fitting_truth_mm": "error there (mm)",
        }
    )
    order = {t: i for i, t in enumerate(order_algorithms(comp["treatment"]))}
    comp = comp.sort_values(
        ["layout", "budget", "treatment"],
        key=lambda c: c.map(order) if c.name == "treatment" else c,
    )
    return [*md, markdown_table(comp), ""]


def _optimum_floors(tracked: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Per ``by`` group, over the frames where the optimum was searched: how many
    (``optimum_frames``), the optimum's mean error and fitness, and the truth's fitness and
    holding still's error on those same frames."""
    searched = tracked[tracked["optimum_error_mm"].notna()]
    out = searched.groupby(by).agg(
        optimum_frames=("optimum_error_mm", "size"),
        optimum_error_mm=("optimum_error_mm", "mean"),
        optimum_hold_error_mm=("hold_error_mm", "mean"),
        optimum_fitness=("optimum_fitness", "mean"),
        optimum_truth_fitness=("truth_fitness", "mean"),
    )
    out = out.reset_index()
    keys = tracked[by].drop_duplicates()
    out = keys.merge(out, on=by, how="left")
    out["optimum_frames"] = out["optimum_frames"].fillna(0).astype(np.int64)
    return out


def mask_quality_section(quality: pd.DataFrame, tables: Path) -> list[str]:
    """The "Mask quality" section; writes ``tables/mask_quality.csv`` ("n/a": no exact
    silhouettes to compare with). ``quality``: :func:`mocap_gym.bench.reference.mask_quality_table`.
    """
    quality.to_csv(tables / "mask_quality.csv", index=False, na_rep="n/a")
    md = [
        "## Mask quality: the masks against the exact silhouettes",
        "",
        "Per sequence, over the tracked frames: IoU, precision and recall of the foreground "
        "masks the fitness reads against the subject's exact visible silhouettes (all cameras "
        "pooled per frame), the mean over frames and the worst frame. Masks worse than exact "
        "move the fitness optimum away from the true pose (see the reference floors). "
        "*n/a*: the sequence keeps no exact silhouettes (real data).",
        "",
    ]
    if quality.empty:
        return [*md, "_No sequence._", ""]
    return [*md, markdown_table(quality.astype(object).where(quality.notna(), "n/a")), ""]


def _protocol_key(table: pd.DataFrame) -> list[str]:
    """``["protocol"]`` when ``table`` holds several protocols, else ``[]``."""
    if "protocol" in table.columns and table["protocol"].nunique() > 1:
        return ["protocol"]
    return []


def tracking_shown_table(frames: pd.DataFrame, refs: pd.DataFrame) -> pd.DataFrame:
    """Per (layout, budget, sequence[, protocol]): does the sequence show tracking?

    ``frames``: valid result frames with a ``treatment`` column; ``refs``:
    :func:`mocap_gym.bench.reference.reference_table`. Columns: ``frames`` (tracked frames
    with a valid error), ``hold_error_mm``, ``best`` (the treatment of lowest mean error over
    those frames), ``best_error_mm``, ``best_over_hold``, ``best_fits_truth`` (the share of its
    frames whose estimate fits the masks at least as well as the true pose; NaN without a true
    pose), ``truth_error_mm`` (the reachable truth's error: the true pose with the DOF outside
    the layout held at the start pose, as every run holds them; what the layout itself costs)
    and ``truth_over_hold``, ``optimum_error_mm`` (the fitness's optimum near the truth, NaN if
    not computed),
    ``optimum_over_hold`` (against holding still on the same frames, those the optimum was
    searched on) and ``verdict`` (``shows tracking``: best / hold at most
    :data:`SHOWN_RATIO`; ``beaten, not halved``; ``not beaten``; ``nothing to track``: holding
    still is exact on those frames).
    """
    from mocap_gym.bench.reference import compare_with_references

    cols = [
        "layout", "budget", "sequence", "protocol", "frames", "hold_error_mm", "best",
        "best_error_mm", "best_over_hold", "best_fits_truth", "truth_error_mm",
        "truth_over_hold", "optimum_error_mm", "optimum_over_hold", "verdict",
    ]  # fmt: skip
    by_protocol = ["protocol"] if "protocol" in frames.columns else []
    group = ["layout", "budget", "sequence", *by_protocol]
    per = compare_with_references(frames, refs, by=(*group, "treatment"))
    if per.empty:
        return pd.DataFrame(columns=cols)
    best = per.loc[per.groupby(group, sort=True)["mean_error_mm"].idxmin()].reset_index(drop=True)
    where = ["layout", "sequence", *by_protocol]
    truth = tracked_references(frames, refs).groupby(where)["truth_error_mm"].mean()
    best = best.merge(truth.reset_index(), on=where, how="left")
    if "optimum_error_mm" in refs.columns:
        optimum = _optimum_floors(tracked_references(frames, refs), where)
        best = best.merge(
            optimum[[*where, "optimum_error_mm", "optimum_hold_error_mm"]], on=where, how="left"
        )
    else:
        best["optimum_error_mm"] = best["optimum_hold_error_mm"] = np.nan
    hold = best["mean_hold_error_mm"].where(best["mean_hold_error_mm"] > 0)
    ratio = best["mean_error_mm"] / hold
    # the optimum against holding still on the frames it was searched on
    optimum_hold = best["optimum_hold_error_mm"].where(best["optimum_hold_error_mm"] > 0)
    verdict = np.select(
        [hold.isna(), ratio <= SHOWN_RATIO, ratio < 1.0],
        ["nothing to track", "shows tracking", "beaten, not halved"],
        "not beaten",
    )
    out = best.rename(
        columns={
            "mean_hold_error_mm": "hold_error_mm",
            "treatment": "best",
            "mean_error_mm": "best_error_mm",
            "fits_as_well_as_truth": "best_fits_truth",
        }
    ).assign(
        best_over_hold=ratio,
        truth_over_hold=best["truth_error_mm"] / hold,
        optimum_over_hold=best["optimum_error_mm"] / optimum_hold,
        verdict=verdict,
    )
    if not by_protocol:
        out["protocol"] = ""
    out["protocol"] = out["protocol"].fillna("").astype(str)
    return out[cols]


def _shown_sentence(r: pd.Series, with_protocol: bool = True) -> str:
    where = f"{r['sequence']}" + (f" under `{r['protocol']}`" if with_protocol else "")
    where += f" ({r['layout']} DOF, {int(r['budget'])} evaluations)"
    best = (
        f"the best tracker, {r['best']}, is {r['best_error_mm']:.1f} mm off against "
        f"{r['hold_error_mm']:.1f} mm for holding still ({r['best_over_hold']:.2f})"
    )
    if r["verdict"] == "shows tracking":
        return f"- **{where}: shows tracking**: {best}."
    if r["verdict"] == "nothing to track":
        return (
            f"- **{where}: nothing to track**: holding the runs' start pose is exact on these "
            f"frames (the subject does not move from it); the best tracker, {r['best']}, is "
            f"{r['best_error_mm']:.1f} mm off."
        )
    head = (
        "no tracker beats holding still"
        if r["verdict"] == "not beaten"
        else "every tracker's error is above half of holding still"
    )
    line = f"- **{where}: {head}**: {best}."
    reach = r.get("truth_error_mm", np.nan)
    if pd.notna(reach) and reach > 0.05:
        line += (
            f" The {r['layout']}-DOF model's reach is itself {reach:.1f} mm off "
            f"({r['truth_over_hold']:.2f} of holding still): the true pose with the DOF outside "
            "the layout held at the start pose, as every run holds them, so part of the motion "
            "is out of this model's reach."
        )
    opt, fits = r["optimum_error_mm"], r["best_fits_truth"]
    if pd.notna(opt):
        line += (
            f" The fitness's own optimum near the truth is {opt:.1f} mm off "
            f"({r['optimum_over_hold']:.2f} of holding still)"
        )
        if r["optimum_over_hold"] > SHOWN_RATIO:
            return line + (
                ": with these masks and this tracking model no search can be expected to halve "
                "holding still here; the sequence moves too little for them, so read the "
                "comparison of the algorithms on the other sequences."
            )
        line += "."
    if pd.notna(fits) and fits >= 0.5:
        line += (
            f" {r['best']}'s estimates fit the masks at least as well as the true pose on "
            f"{fits:.0%} of the frames: the fitness (the masks' errors, the tracking model's "
            "shape), not the search, keeps them from the truth, and more evaluations will not "
            "remove that."
        )
    elif pd.notna(fits):
        line += (
            f" {r['best']}'s estimates fit the masks worse than the true pose on {1 - fits:.0%} "
            "of the frames: the search is what falls short."
        )
    return line


def tracking_shown_section(frames: pd.DataFrame, refs: pd.DataFrame, tables: Path) -> list[str]:
    """The "Does each sequence show tracking?" section; writes ``tables/tracking_shown.csv``."""
    shown = tracking_shown_table(frames, refs)
    shown.to_csv(tables / "tracking_shown.csv", index=False)
    md = [
        "## Does each sequence show tracking?",
        "",
        "A sequence shows tracking when its best tracker's mean error is at most "
        f"{SHOWN_RATIO:g} of holding the start pose still (not tracking at all), over the same "
        "frames. Where it does not, the reference floors below say whether the fitness allows "
        "better (`tables/tracking_shown.csv`).",
        "",
    ]
    if shown.empty:
        return [*md, "_No frame of the results matches the references._", ""]
    one_protocol = shown["protocol"].nunique() <= 1
    lines = [_shown_sentence(r, with_protocol=not one_protocol) for _, r in shown.iterrows()]
    return [*md, *lines, ""]
