"""Reference floors of a grid: the error of not tracking, and the fitness of the true pose.

A tracker's error means little on its own: on a near-static stretch holding the start pose is
already accurate, and a fitness whose optimum is not at the true pose (mask noise, shadows, the
model's approximate shape) pulls every optimizer away from it. :func:`reference_table` computes,
per (sequence, layout, frame), with the same backend, resolution and tracking model as the runs:

================  =============================================================================
column            meaning
================  =============================================================================
hold_error_mm     eq. 20 error of *not tracking*: the runs' start pose (the initial pose, or the
                  truth before the grid's first frame) held on every frame
                  (:func:`mocap_gym.tracking.tracker.hold_baseline`). A tracker that does not
                  beat it has not followed the motion.
hold_fitness      fitness (eq. 5) of that held pose
truth_error_mm    eq. 20 error of the *reachable truth*: the true values of the layout's DOF,
                  the other DOF where every run holds them (at the start pose, since an
                  estimate takes them from its start): what the layout itself costs; NaN
                  without a true pose (real data)
truth_fitness     fitness of that reachable truth; NaN without a true pose
optimum_error_mm  eq. 20 error of the *fitness's optimum near the truth*: the best pose of a
                  long search started at the reachable truth
                  (:func:`mocap_gym.tracking.optimum.optimum_baseline`), on at most
                  :data:`OPTIMUM_FRAMES` tracked frames spread evenly (every k-th from the
                  first; NaN on the others, and without a true pose). What the fitness
                  itself costs: more evaluations do not remove it, and where it is close to
                  ``hold_error_mm`` the sequence leaves no room to show tracking
optimum_fitness   fitness of that optimum (at most ``truth_fitness`` of the same frame: the
                  search starts at the truth and scores it with the same fitness)
================  =============================================================================

One row per (sequence, layout, protocol, frame): the fitness columns are each protocol's (its
fitness kind and tracking-model geometry); protocols that score alike share one computation.

Reading a run against them (:func:`compare_with_references`): an estimate that fits the masks
at least as well as the truth (``fitness <= truth_fitness``) yet is far from it is limited by
the *fitness*: more evaluations would not help. An estimate that fits worse than the truth is
limited by the *search*. None of these numbers costs a run's budget; they are diagnostics.

:func:`mask_quality_table` says how good the masks the fitness reads are: per sequence, the
IoU, precision and recall of its foreground masks against its exact silhouettes over the
grid's frames (:func:`mocap_gym.datasets.synthetic.noise.sequence_mask_quality`), as the mean
and the worst frame; NaN for a sequence without exact silhouettes (real data).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd

__all__ = [
    "MASK_QUALITY_COLUMNS",
    "OPTIMUM_FRAMES",
    "REFERENCE_COLUMNS",
    "align_references",
    "compare_with_references",
    "mask_quality_table",
    "reference_table",
]

#: Columns of :func:`reference_table`.
REFERENCE_COLUMNS = (
    "sequence",
    "layout",
    "protocol",
    "frame",
    "hold_error_mm",
    "hold_fitness",
    "truth_error_mm",
    "truth_fitness",
    "optimum_error_mm",
    "optimum_fitness",
)

#: :func:`reference_table` searches for the fitness's optimum on at most this many tracked frames
#: of a sequence (every k-th, k = ceil(frames / OPTIMUM_FRAMES)): each search costs
#: :data:`~mocap_gym.tracking.optimum.OPTIMUM_EVALUATIONS` evaluations.
OPTIMUM_FRAMES = 6


#: Columns of :func:`mask_quality_table`.
MASK_QUALITY_COLUMNS = (
    "sequence",
    "frames",
    "iou_mean",
    "iou_min",
    "precision_mean",
    "precision_min",
    "recall_mean",
    "recall_min",
)


def _reference_rows(
    sp, sequence_name: str, frames: tuple | None, optimum_frames: int | None
) -> pd.DataFrame:
    from mocap_gym.problem.frame_start import frame_indices, start_pose
    from mocap_gym.tracking.optimum import optimum_baseline
    from mocap_gym.tracking.tracker import hold_baseline

    seq = sp.sequence
    window = None if frames is None else slice(*frames)
    idx = frame_indices(len(seq), window)
    hold = start_pose(seq, int(idx[0])) if idx.size else None
    hold_err = hold_baseline(sp, frames=window)
    n = idx.size
    hold_fit = np.empty(n)
    truth_err = np.full(n, np.nan)
    truth_fit = np.full(n, np.nan)
    # the truth as the runs can reach it: the layout's DOF true, the others where every run
    # holds them (at the start pose: an estimate takes the DOF outside the layout from its start)
    lay = sp.layout
    truth = None if seq.poses is None else lay.to_full(lay.from_full(seq.poses), base=hold)
    for i, t in enumerate(idx):
        ok = truth is not None and np.all(np.isfinite(truth[t]))
        poses = np.stack([hold, truth[t]]) if ok else hold[None]
        # the runs' own fitness (kind, geometry), as the optimum's search scores the truth
        fit = sp.score(poses, sp.foreground(int(t)))
        hold_fit[i] = fit[0]
        if ok:
            truth_fit[i] = fit[1]
            truth_err[i] = sp.error_mm(truth[t], int(t))
    opt_err = np.full(n, np.nan)
    opt_fit = np.full(n, np.nan)
    if optimum_frames and truth is not None and n:
        o = optimum_baseline(sp, frames=window, every=-(-n // optimum_frames))
        where = np.searchsorted(idx, o.frames)
        opt_err[where], opt_fit[where] = o.error_mm, o.fitness
    return pd.DataFrame(
        {
            "sequence": sequence_name,
            "layout": sp.layout.name,
            "frame": idx.astype(np.int64),
            "hold_error_mm": hold_err,
            "hold_fitness": hold_fit,
            "truth_error_mm": truth_err,
            "truth_fitness": truth_fit,
            "optimum_error_mm": opt_err,
            "optimum_fitness": opt_fit,
        }
    )


def reference_table(
    specs: Iterable,
    progress: bool = False,
    optimum_frames: int | None = OPTIMUM_FRAMES,
    workers: int = 1,
) -> pd.DataFrame:
    """The reference floors of the (sequence, layout, protocol) triples of ``specs`` (grid
    ``RunSpec``s).

    One row per (sequence, layout, protocol, frame) over the frames the grid tracks; the held
    pose is the one those runs start from (:func:`mocap_gym.problem.frame_start.start_pose`).
    ``optimum_frames``: search the fitness's optimum on at most this many tracked frames of each
    sequence, spread evenly (None or 0: not at all, the optimum columns NaN). Protocols that
    score alike (fitness kind and geometry) share one computation. ``workers`` > 1: the
    computations run on that many processes (``spawn``), with the same result (each frame's
    search draws from its own seeded generator). A sequence that cannot be loaded, or two runs
    of one (sequence, layout) with different source, backend, resolution, tracking model or
    frames, raise ``ValueError``.
    """
    from mocap_gym._values import integer

    workers = integer(workers, "workers", 1)
    chosen: dict[tuple[str, str, str], object] = {}
    setting_of: dict[tuple[str, str], tuple] = {}
    for spec in specs:
        setting = (spec.source, spec.backend, spec.resolution, spec.model_subject, spec.frames)
        old = setting_of.setdefault((spec.sequence, spec.layout), setting)
        if old != setting:
            raise ValueError(
                f"sequence {spec.sequence!r}, layout {spec.layout}: runs differ in source, "
                "backend, resolution, tracking model or frames; one reference cannot serve both"
            )
        chosen.setdefault((spec.sequence, spec.layout, spec.protocol), spec)
    items = sorted(chosen.items())
    todo: dict[tuple, object] = {}  # one computation per scoring
    for (name, layout, _), spec in items:
        p = spec.protocol_object()
        todo.setdefault((name, layout, p.fitness, p.geometry), spec)
    done = _compute(todo, optimum_frames, workers, progress)
    parts = []
    for (name, layout, protocol), spec in items:
        p = spec.protocol_object()
        parts.append(done[(name, layout, p.fitness, p.geometry)].assign(protocol=protocol))
    if not parts:
        return pd.DataFrame({c: pd.Series(dtype=object) for c in REFERENCE_COLUMNS})
    return pd.concat(parts, ignore_index=True)[list(REFERENCE_COLUMNS)]


def _one_reference(item: tuple) -> pd.DataFrame:
    """The reference rows of one (scoring key, spec, optimum frames) (a worker's task)."""
    from threadpoolctl import threadpool_limits

    from mocap_gym.bench.runner import cached_sequence_problem

    (name, *_), spec, optimum_frames = item
    try:
        sp = cached_sequence_problem(spec)
    except Exception as e:
        raise ValueError(f"sequence {name!r} ({spec.source}) cannot be loaded: {e}") from e
    # one BLAS thread, as a tracked run has: pycma's small matrices gain nothing from more, and
    # several processes of several threads each would oversubscribe the cores
    with threadpool_limits(limits=1, user_api="blas"):
        return _reference_rows(sp, name, spec.frames, optimum_frames)


def _compute(todo: dict, optimum_frames, workers: int, progress: bool) -> dict:
    """{scoring key: reference rows} of every computation in ``todo`` ({key: spec})."""
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc="reference floors", unit="seq")
    out: dict = {}
    try:
        if workers == 1 or len(todo) < 2:
            for key, spec in todo.items():
                out[key] = _one_reference((key, spec, optimum_frames))
                if bar is not None:
                    bar.update()
            return out
        from mocap_gym.bench.executors import ProcessExecutor

        ex = ProcessExecutor(min(workers, len(todo)))
        tasks = [(key, spec, optimum_frames) for key, spec in todo.items()]
        try:
            for (key, _, _), rows, err in ex.map_unordered(_one_reference, tasks):
                if err is not None:
                    raise ValueError(str(err).strip().splitlines()[-1])
                out[key] = rows
                if bar is not None:
                    bar.update()
        finally:
            ex.close()
        return out
    finally:
        if bar is not None:
            bar.close()


def align_references(frames: pd.DataFrame, refs: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """``(refs, keys)`` to merge result rows with reference rows on.

    The keys are (sequence, layout, frame), plus protocol where both tables have that column;
    where only the references have it (results written before protocols), one reference row is
    kept per (sequence, layout, frame).
    """
    keys = ["sequence", "layout", "frame"]
    if "protocol" in refs.columns:
        if "protocol" in frames.columns:
            return refs, [*keys, "protocol"]
        refs = refs.drop_duplicates(keys).drop(columns="protocol")
    return refs, keys


def _one_spec_per(specs: Iterable, key) -> dict:
    """``{key(spec): spec}``, first spec of each key kept."""
    chosen: dict = {}
    for spec in specs:
        chosen.setdefault(key(spec), spec)
    return chosen


def mask_quality_table(specs: Iterable) -> pd.DataFrame:
    """Mask quality of each sequence of ``specs`` (grid ``RunSpec``s) over the frames the grid
    tracks: one row per sequence, columns :data:`MASK_QUALITY_COLUMNS` (IoU, precision and
    recall of the masks against the exact silhouettes, the mean over frames and the worst
    frame; see :func:`mocap_gym.datasets.synthetic.noise.sequence_mask_quality`).

    A sequence without exact silhouettes gets NaN in the quality columns. A sequence that
    cannot be loaded raises ``ValueError``.
    """
    from mocap_gym.datasets.resolver import load_source
    from mocap_gym.datasets.synthetic.noise import sequence_mask_quality

    rows = []
    for name, spec in sorted(_one_spec_per(specs, lambda s: s.sequence).items()):
        try:
            seq = load_source(spec.source)
        except Exception as e:
            raise ValueError(f"sequence {name!r} ({spec.source}) cannot be loaded: {e}") from e
        window = range(len(seq)) if spec.frames is None else range(len(seq))[slice(*spec.frames)]
        try:
            row = sequence_mask_quality(seq, frames=window)
        except ValueError:  # no exact silhouettes (or no frame): nothing to compare with
            row = {"frames": len(window)}
        rows.append({"sequence": name, **row})
    out = pd.DataFrame(rows, columns=list(MASK_QUALITY_COLUMNS))
    return out.astype({c: float for c in MASK_QUALITY_COLUMNS[2:]})


def compare_with_references(
    frames: pd.DataFrame,
    references: pd.DataFrame,
    by: tuple[str, ...] = ("treatment", "layout", "budget"),
) -> pd.DataFrame:
    """Per ``by`` group (default treatment × layout × budget; add ``"sequence"`` for one row per
    sequence): the runs' frames read against the reference floors.

    ``frames``: valid result frames with a ``treatment`` column (as the report builds them);
    ``references``: :func:`reference_table`. Columns: ``frames`` (matched frames with a valid
    error), ``mean_error_mm``, ``mean_hold_error_mm`` (the same frames, not tracking),
    ``beats_hold`` (share of frames with error < hold error), ``mean_fitness_gap``
    (mean of fitness − truth fitness; < 0: the estimates fit better than the truth),
    ``fits_as_well_as_truth`` (share of frames with fitness <= truth fitness) and
    ``error_when_fitting_truth_mm`` (mean error over those frames: the fitness-limited error).
    """
    references, keys = align_references(frames, references)
    m = frames.merge(references, on=keys, how="inner")
    m = m[m["error_mm"].notna() & m["hold_error_mm"].notna()]
    if m.empty:
        return pd.DataFrame()
    m = m.assign(
        _beats=(m["error_mm"] < m["hold_error_mm"]).astype(float),
        _gap=m["fitness"] - m["truth_fitness"],
        _fits=np.where(
            m["truth_fitness"].notna(), (m["fitness"] <= m["truth_fitness"]).astype(float), np.nan
        ),
    )
    m["_err_fit"] = m["error_mm"].where(m["_fits"] == 1.0)
    g = m.groupby(list(by), sort=False)
    out = g.agg(
        frames=("error_mm", "size"),
        mean_error_mm=("error_mm", "mean"),
        mean_hold_error_mm=("hold_error_mm", "mean"),
        beats_hold=("_beats", "mean"),
        mean_fitness_gap=("_gap", "mean"),
        fits_as_well_as_truth=("_fits", "mean"),
        error_when_fitting_truth_mm=("_err_fit", "mean"),
    ).reset_index()
    return out
