"""The report's sections on the references of a grid (:mod:`mocap_gym.bench.reference`): the
reference floors (not tracking, the fitness of the true pose) and the quality of the masks."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from mocap_gym.bench import stats as st
from mocap_gym.bench.markdown import markdown_table

__all__ = ["mask_quality_section", "reference_section", "tracked_references"]


def tracked_references(frames: pd.DataFrame, refs: pd.DataFrame) -> pd.DataFrame:
    """The reference rows of the (sequence, layout, frame) triples the runs tracked."""
    keys = ["sequence", "layout", "frame"]
    return refs.merge(frames[keys].drop_duplicates(), on=keys, how="inner")


def reference_section(frames: pd.DataFrame, refs: pd.DataFrame, tables: Path) -> list[str]:
    """The "Reference floors" section (see :mod:`mocap_gym.bench.reference`)."""
    from mocap_gym.bench.reference import compare_with_references

    md = ["## Reference floors: not tracking, and the fitness of the true pose", ""]
    refs.to_csv(tables / "references.csv", index=False)
    if frames.empty:
        return [*md, "_No valid frame to compare._", ""]
    per_seq = (
        tracked_references(frames, refs)
        .groupby(["layout", "sequence"])
        .agg(
            frames=("frame", "size"),
            hold_error_mm=("hold_error_mm", "mean"),
            truth_error_mm=("truth_error_mm", "mean"),
            hold_fitness=("hold_fitness", "mean"),
            truth_fitness=("truth_fitness", "mean"),
        )
        .reset_index()
    )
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
        "scored by the same fitness (backend, resolution, tracking model) as the runs. "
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
    order = {t: i for i, t in enumerate(st.order_algorithms(comp["treatment"]))}
    comp = comp.sort_values(
        ["layout", "budget", "treatment"],
        key=lambda c: c.map(order) if c.name == "treatment" else c,
    )
    return [*md, markdown_table(comp), ""]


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
