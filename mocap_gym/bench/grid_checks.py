"""The checks of :meth:`mocap_gym.bench.grid.Grid.validate`: everything that can be checked
without running, each returning the problems found (messages name the setting, what was
expected and what came)."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from mocap_gym.bench.run_spec import HIER_PREFIX, Algorithm

if TYPE_CHECKING:
    from mocap_gym.bench.grid import Grid

__all__ = [
    "check_algorithms",
    "check_field_types",
    "check_layouts",
    "check_scalars",
    "check_sequence_names",
    "try_build",
]


def _is_int(v: Any) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool)


def _list_of(test, v: Any) -> bool:
    return isinstance(v, list | tuple) and all(test(x) for x in v)


def _is_frames(v: Any) -> bool:
    if v is None or _is_int(v):
        return True
    return (
        isinstance(v, list | tuple)
        and len(v) == 2
        and _is_int(v[0])
        and (v[1] is None or _is_int(v[1]))
    )


#: field -> (what it must be, test of a value as the grid file gives it)
FIELD_TYPES: dict[str, tuple[str, Any]] = {
    "name": ("a string", lambda v: isinstance(v, str)),
    "description": ("a string", lambda v: isinstance(v, str)),
    "layouts": (
        "a layout name or a list of them (strings such as '39')",
        lambda v: (
            isinstance(v, str)
            or _is_int(v)
            or _list_of(lambda x: isinstance(x, str) or _is_int(x), v)
        ),
    ),
    "budgets": ("an int or a list of ints", lambda v: _is_int(v) or _list_of(_is_int, v)),
    "sequences": (
        "a sequence reference or a list of them (strings)",
        lambda v: isinstance(v, str) or _list_of(lambda x: isinstance(x, str), v),
    ),
    "seeds": (
        "a count or a list of seed indices (ints)",
        lambda v: _is_int(v) or _list_of(_is_int, v),
    ),
    "seed": ("an int", _is_int),
    "backend": ("a string", lambda v: isinstance(v, str)),
    "resolution": (
        "[width, height] (two ints) or omitted",
        lambda v: v is None or (_list_of(_is_int, v) and len(v) == 2),
    ),
    "frames": ("N (an int), [start, stop] (ints, stop may be null) or omitted", _is_frames),
    "model_subject": ("a string", lambda v: isinstance(v, str)),
    "algorithms": (
        "an algorithm or a list of them (names or tables {name, options})",
        lambda v: isinstance(v, str | Mapping | list | tuple),
    ),
    "protocols": (
        "a protocol or a list of them (names, TOML paths or tables)",
        lambda v: isinstance(v, str | Mapping | list | tuple) or hasattr(v, "rules_for"),
    ),
    "anytime": ("true or false", lambda v: isinstance(v, bool)),
    "paired_seeds": ("true or false", lambda v: isinstance(v, bool)),
}


def check_field_types(values: dict[str, Any]) -> list[str]:
    """Problems of the grid fields in ``values`` whose type is not the one the schema says
    (:data:`FIELD_TYPES`; each algorithm and protocol is checked as it is parsed)."""
    return [
        f"{key} must be {what}, got {values[key]!r} ({type(values[key]).__name__})"
        for key, (what, test) in FIELD_TYPES.items()
        if key in values and not test(values[key])
    ]


def check_sequence_names(seqs: list[tuple[str, str, str]]) -> list[str]:
    """Problems of the expanded sequences ``[(ref, short name, source)]``: two refs, one name."""
    problems = []
    shorts: dict[str, str] = {}
    for ref, short, _ in seqs:
        if short in shorts and shorts[short] != ref:
            problems.append(
                f"sequences {shorts[short]!r} and {ref!r} share the name {short!r} in the "
                "results; run them in separate grids"
            )
        shorts.setdefault(short, ref)
    return problems


def check_scalars(grid: Grid) -> list[str]:
    """Problems of the grid's algorithm list, budgets, seeds, resolution, frames and backend."""
    p = []
    if not grid.algorithms:
        p.append("the grid has no algorithms")
    names = [(a.name, a.options_json) for a in grid.algorithms]
    dups = sorted({f"{n}{o}" for n, o in names if names.count((n, o)) > 1})
    if dups:
        p.append(f"algorithms listed twice with the same options: {dups}")
    if not grid.budgets:
        p.append("the grid has no budgets")
    for b in grid.budgets:
        if isinstance(b, bool) or not isinstance(b, int | np.integer) or b < 1:
            p.append(f"a budget is an int >= 1 (evaluations per frame), got {b!r}")
    if isinstance(grid.seeds, bool):
        p.append(f"seeds is a count or a list of seed indices, got {grid.seeds!r}")
    elif isinstance(grid.seeds, int):
        if grid.seeds < 1:
            p.append(f"seeds (a count) must be >= 1, got {grid.seeds}")
    else:
        try:
            idx = [s for s in grid.seeds]
        except TypeError:
            idx = None
        if (
            idx is None
            or not idx
            or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in idx)
        ):
            p.append(f"seeds is a count or a non-empty list of ints >= 0, got {grid.seeds!r}")
        elif len(set(idx)) != len(idx):
            p.append(f"seed indices listed twice: {idx}")
    if isinstance(grid.seed, bool) or not isinstance(grid.seed, int) or grid.seed < 0:
        p.append(f"the grid seed is an int >= 0, got {grid.seed!r}")
    if grid.resolution is not None and (
        len(grid.resolution) != 2 or not all(isinstance(v, int) and v > 0 for v in grid.resolution)
    ):
        p.append(f"resolution is [width, height] in pixels, got {list(grid.resolution)!r}")
    fr = grid.frames
    if fr is not None:
        if isinstance(fr, bool):
            p.append(f"frames is N (first N), [start, stop] or omitted, got {fr!r}")
        elif isinstance(fr, int):
            if fr < 1:
                p.append(f"frames (first N) must be >= 1, got {fr}")
        elif (
            len(fr) != 2
            or not isinstance(fr[0], int)
            or fr[0] < 0
            or not (fr[1] is None or (isinstance(fr[1], int) and fr[1] > fr[0]))
        ):
            p.append(f"frames is N (first N), [start, stop] with 0 <= start < stop, got {fr!r}")
    try:
        from mocap_gym.rendering import backends

        if grid.backend not in backends():
            p.append(f"unknown rendering backend {grid.backend!r}; available: {list(backends())}")
    except ImportError as e:  # pragma: no cover - the package is part of mocap_gym
        p.append(f"cannot import the renderers: {e}")
    return p


def check_layouts(grid: Grid, problems: list[str]) -> list[Any]:
    """The grid's layouts that exist; the problems of the others are appended to ``problems``."""
    from mocap_gym.body.layouts import get_layout

    ok = []
    if not grid.layouts:
        problems.append("the grid has no layouts")
    for name in grid.layouts:
        try:
            ok.append(get_layout(name))
        except ValueError as e:
            problems.append(str(e))
    return ok


def check_algorithms(grid: Grid, layouts: Iterable[Any]) -> list[str]:
    """Build each optimizer once per (layout, budget) with its options; collect the errors."""
    import optimizers

    problems: list[str] = []
    layouts = list(layouts)
    budgets = [b for b in grid.budgets if isinstance(b, int) and b >= 1]
    for algo in grid.algorithms:
        base = algo.optimizer
        if not base:
            problems.append(f"algorithm {algo.name!r} names no optimizer after {HIER_PREFIX!r}")
            continue
        try:
            known = optimizers.options_of(base)
        except ValueError:
            close = difflib.get_close_matches(base, optimizers.names(), n=5, cutoff=0.5)
            if algo.hierarchical:
                close = [HIER_PREFIX + c for c in close]
            else:
                close += difflib.get_close_matches(
                    base, [HIER_PREFIX + n for n in optimizers.names()], n=2, cutoff=0.7
                )
            problems.append(
                f"unknown algorithm {algo.name!r}; close matches: {', '.join(close) or 'none'}. "
                f"Known: {', '.join(optimizers.names())} (prefix h- for the hierarchical "
                "variant; ng:<Name> for nevergrad's)"
            )
            continue
        if known is not None:
            unknown = sorted(set(algo.options) - set(known))
            if unknown:
                problems.append(
                    f"{algo.name!r} does not take option(s) {unknown}; it accepts: "
                    f"{', '.join(known) or 'no options'}"
                )
                continue
        seen: set[str] = set()
        for layout in layouts:
            for budget in budgets:
                msg = try_build(grid, algo, layout, budget)
                if msg and msg not in seen:
                    seen.add(msg)
                    problems.append(msg)
    return problems


def try_build(grid: Grid, algo: Algorithm, layout, budget: int) -> str | None:
    """Why ``algo`` cannot be built on ``layout`` at ``budget`` under a protocol of the grid, or None."""
    from mocap_gym.problem import validate_algorithm

    where = f"{algo.name!r} with options {algo.options_json} on the {layout.name}-DOF layout at budget {budget}"
    for protocol in grid.protocols:
        try:
            validate_algorithm(algo.name, layout.name, budget, protocol, dict(algo.options))
        except (ValueError, TypeError) as e:
            return f"{where} under protocol {protocol.name!r} cannot be built: {e}"
    return None
