"""Experiments as data: a :class:`Grid` of tracking runs (the paper's experiment, §5).

A grid is the product algorithm × DOF layout × budget × sequence × seed, plus a *context*
shared by every run (grid seed, rendering backend, working resolution, frames, model subject).
It is built in Python, or loaded from TOML (:mod:`tomllib`) or YAML::

    name = "mine"
    layouts = ["39"]
    budgets = [500]
    sequences = ["builtin-small"]        # a suite, "suite/sequence", a registered name,
                                         # or "package.module:function" returning a Sequence
    seeds = 5                            # a count (seed indices 0..4) or a list of indices
    seed = 2024                          # the grid seed
    frames = 20                          # first 20 frames; [start, stop]; omitted: all
    backend = "fast"
    resolution = [160, 120]              # optional (width, height); omitted: the sequence's
    algorithms = ["apf", "cmaes", "h-cmaes"]   # bare names, or tables:

    [[algorithms]]
    name = "de"
    options = { crossover = 0.5 }

An algorithm name is any name of :func:`optimizers.names` (``ng:<Name>`` too); the prefix ``h-``
asks for the hierarchical variant, i.e. ``track(..., hierarchy="paper")`` with the optimizer
named after the prefix (the paper's H-CMAES, H-DE, H-PSO).

Presets ship as TOML files in ``mocap_gym/bench/presets/`` (:func:`preset_names`,
:meth:`Grid.preset`): ``paper`` (the paper's full grid), ``quick`` (a slice that finishes in
minutes) and ``smoke`` (for tests).

**Validation** (:meth:`Grid.validate`) happens before any run and reports every problem at
once: an unknown algorithm (with close matches), an unknown option, a budget an optimizer
cannot work with (each optimizer is built once per layout and budget with the grid's options,
the hierarchical ones for every step of the paper's hierarchy with its share of the budget), a
sequence that is not there, an unknown layout, bad seeds or frames.

**Run identity.** A run is (algorithm, options, layout, budget, sequence, seed index). Its
``run_id`` is a stable hash (SHA-256, 16 hex digits) of these coordinates and of the context;
its RNG seed is ``SeedSequence(grid_seed, spawn_key=<8 words of the same hash>)`` reduced to a
63-bit int, so every run's result is the same whatever the executor, the worker count or the
order of execution. The ``seed`` column of the results is the seed *index* (0..n−1), shared by
every algorithm and layout of a problem, which is what the paired statistics need (the
problem of :mod:`mocap_gym.bench.stats` is (layout, budget, sequence, seed)); the derived RNG
seed is stored as ``rng_seed``.

**Custom sequences.** :func:`register_sequence` adds a name → factory for this process;
factories that are module-level functions travel to worker processes by their
``module:qualname`` (a lambda or a local function works with the serial executor only).
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from mocap_gym.problem.protocol import DEFAULT_PROTOCOL

__all__ = [
    "FORMAT_VERSION",
    "Algorithm",
    "Grid",
    "GridError",
    "RunSpec",
    "load_sequence",
    "preset_names",
    "preset_path",
    "register_sequence",
    "registered_sequences",
    "unregister_sequence",
]

#: Version of the run identity and results layout. A results folder written with another
#: version is refused (see :func:`mocap_gym.bench.runner.check_results_dir`).
FORMAT_VERSION = 2  # 2: the protocol is part of every run's identity

HIER_PREFIX = "h-"
_GRID_KEYS = {
    "protocols",
    "anytime",
    "name",
    "description",
    "algorithms",
    "layouts",
    "budgets",
    "sequences",
    "seeds",
    "seed",
    "backend",
    "resolution",
    "frames",
    "model_subject",
}


class GridError(ValueError):
    """A grid that cannot run; ``problems`` lists every reason found."""

    def __init__(self, problems: list[str], source: str = "grid") -> None:
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{source} is not valid ({len(self.problems)} problem(s)):\n{lines}")


def _canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


# --------------------------------------------------------------------------------------------
# Sequences: resolved by mocap_gym.datasets.resolver (one resolver for the package); the names
# stay importable from here. ``load_sequence`` is the old name of ``load_source``.
# --------------------------------------------------------------------------------------------
from mocap_gym.datasets import resolver as _resolver  # noqa: E402

register_sequence = _resolver.register_sequence
unregister_sequence = _resolver.unregister_sequence
registered_sequences = _resolver.registered_sequences
load_source = _resolver.load_source
load_sequence = load_source
_expand_sequence = _resolver.expand_sequence
_suite_index = _resolver.suite_index


# --------------------------------------------------------------------------------------------
# Algorithms and runs
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Algorithm:
    """An algorithm of the grid: a registry name (``h-`` prefix: hierarchical) and its options."""

    name: str
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def hierarchical(self) -> bool:
        return self.name.startswith(HIER_PREFIX)

    @property
    def optimizer(self) -> str:
        """The registry name given to the tracker (without the ``h-`` prefix)."""
        return self.name[len(HIER_PREFIX) :] if self.hierarchical else self.name

    @property
    def options_json(self) -> str:
        return _canonical_json(dict(self.options))

    @classmethod
    def parse(cls, entry: Any) -> Algorithm:
        if isinstance(entry, Algorithm):
            return entry
        if isinstance(entry, str):
            return cls(entry, {})
        if isinstance(entry, Mapping):
            extra = sorted(set(entry) - {"name", "options"})
            if "name" not in entry or extra:
                raise ValueError(
                    f"an algorithm is a name or a table {{name, options}}, got {dict(entry)!r}"
                )
            options = entry.get("options") or {}
            if not isinstance(options, Mapping):
                raise ValueError(f"options of {entry['name']!r} must be a table, got {options!r}")
            return cls(str(entry["name"]), dict(options))
        raise ValueError(f"an algorithm is a name or a table {{name, options}}, got {entry!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "options": dict(self.options)}


@dataclass(frozen=True)
class RunSpec:
    """One run of a grid: everything a worker needs, picklable, no live objects.

    ``sequence`` is the short name written in the results, ``sequence_ref`` the grid's
    reference to it, ``source`` how a worker loads it (:func:`load_sequence`); ``seed`` the
    seed index, ``rng_seed`` the seed given to :func:`mocap_gym.tracking.tracker.track`.
    """

    run_id: str
    algorithm: str
    options: str  # canonical JSON
    layout: str
    budget: int
    sequence: str
    sequence_ref: str
    source: str
    seed: int
    rng_seed: int
    backend: str
    resolution: tuple[int, int] | None
    frames: tuple[int, int | None] | None
    model_subject: str
    protocol: str = "paper"  # the protocol's name (written in the results)
    protocol_json: str = ""  # its content, canonical JSON (what the worker runs)
    trace_dir: str | None = None  # anytime logs: the worker writes the run's trace here

    def protocol_object(self):
        """The :class:`~mocap_gym.problem.Protocol` this run is measured under."""
        from mocap_gym.problem import Protocol, get_protocol

        if not self.protocol_json:
            return get_protocol(self.protocol)
        return Protocol.from_dict(json.loads(self.protocol_json), f"protocol of run {self.run_id}")

    @property
    def hierarchical(self) -> bool:
        return self.algorithm.startswith(HIER_PREFIX)

    @property
    def optimizer(self) -> str:
        return self.algorithm[len(HIER_PREFIX) :] if self.hierarchical else self.algorithm

    def label(self) -> str:
        opts = "" if self.options == "{}" else self.options
        return (
            f"{self.algorithm}{opts} {self.layout}DOF b{self.budget} {self.sequence} "
            f"seed {self.seed}"
        )


def _identity(coords: Mapping[str, Any], context: Mapping[str, Any]) -> bytes:
    payload = {"format": FORMAT_VERSION, "run": dict(coords), "context": dict(context)}
    return hashlib.sha256(_canonical_json(payload).encode()).digest()


def derive_seed(grid_seed: int, digest: bytes) -> int:
    """The RNG seed of a run: ``SeedSequence(grid_seed, spawn_key=<digest words>)`` → 63 bits."""
    words = tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4))
    ss = np.random.SeedSequence(int(grid_seed), spawn_key=words)
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


# --------------------------------------------------------------------------------------------
# The grid
# --------------------------------------------------------------------------------------------
def _presets_dir() -> Path:
    return Path(str(resources.files("mocap_gym.bench") / "presets"))


def preset_names() -> list[str]:
    """Names of the presets shipped in ``mocap_gym/bench/presets/``."""
    return sorted(p.stem for p in _presets_dir().glob("*.toml"))


def preset_path(name: str) -> Path:
    path = _presets_dir() / f"{name}.toml"
    if not path.is_file():
        close = difflib.get_close_matches(name, preset_names(), n=3, cutoff=0.4)
        raise ValueError(
            f"unknown preset {name!r}; presets: {', '.join(preset_names())}"
            + (f" (did you mean {', '.join(close)}?)" if close else "")
        )
    return path


@dataclass
class Grid:
    """A grid of tracking runs; see the module docstring.

    ===============  =======================  ==============  ==========================================
    field            type                     default         meaning
    ===============  =======================  ==============  ==========================================
    algorithms       list[Algorithm|str|dict] —               registry names, ``h-`` = hierarchical
    layouts          list[str]                ["28", "39"]    DOF layouts
    budgets          list[int]                [500,1500,3000] evaluations per frame
    sequences        list[str]                ["builtin-full"] suites / refs / registered / module:fn
    seeds            int | list[int]          30              count (indices 0..n−1) or indices
    seed             int                      0               the grid seed
    backend          str                      "fast"          rendering backend
    resolution       (int, int) | None        None            working (width, height); None: native
    frames           int | (int, int) | None  None            first N frames / [start, stop) / all
    model_subject    str                      "sequence"      see :class:`~mocap_gym.problem.SequenceProblem`
    protocols        list[str | table]        ["fair"]        tracking protocols: names, TOML paths or tables
    anytime          bool                     false           keep every evaluation: anytime logs in OUT/anytime
    name             str                      "custom"        a label (not part of run identity)
    description      str                      ""              free text
    ===============  =======================  ==============  ==========================================
    """

    algorithms: list[Any]
    layouts: list[str] = field(default_factory=lambda: ["28", "39"])
    budgets: list[int] = field(default_factory=lambda: [500, 1500, 3000])
    sequences: list[str] = field(default_factory=lambda: ["builtin-full"])
    seeds: int | list[int] = 30
    seed: int = 0
    backend: str = "fast"
    resolution: tuple[int, int] | None = None
    frames: int | tuple[int, int | None] | None = None
    model_subject: str = "sequence"
    protocols: list[Any] = field(default_factory=lambda: [DEFAULT_PROTOCOL])
    anytime: bool = False
    name: str = "custom"
    description: str = ""

    def __post_init__(self) -> None:
        from mocap_gym.problem import Protocol, resolve_protocol

        if isinstance(self.protocols, str | Mapping | Protocol):
            self.protocols = [self.protocols]
        resolved, bad = [], []
        for p in self.protocols or []:
            try:
                resolved.append(resolve_protocol(p))
            except ValueError as e:
                bad.append(str(e))
        if bad:
            raise GridError(bad)
        if not resolved:
            raise GridError(["the grid needs at least one protocol (e.g. protocols = ['fair'])"])
        names = [p.name for p in resolved]
        if len(set(names)) != len(names):
            raise GridError([f"protocol names must differ within a grid, got {names}"])
        self.protocols = resolved
        if isinstance(self.algorithms, str | Mapping):
            self.algorithms = [self.algorithms]
        problems = []
        algos = []
        for a in self.algorithms:
            try:
                algos.append(Algorithm.parse(a))
            except ValueError as e:
                problems.append(str(e))
        self.algorithms = algos
        if isinstance(self.layouts, str | int):
            self.layouts = [self.layouts]
        self.layouts = [str(x) for x in self.layouts]
        if isinstance(self.budgets, int):
            self.budgets = [self.budgets]
        if isinstance(self.sequences, str):
            self.sequences = [self.sequences]
        self.sequences = list(self.sequences)
        if self.resolution is not None:
            self.resolution = tuple(self.resolution)  # type: ignore[assignment]
        if isinstance(self.frames, list):
            self.frames = tuple(self.frames)  # type: ignore[assignment]
        if problems:
            raise GridError(problems)

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "grid") -> Grid:
        if not isinstance(data, Mapping):
            raise GridError(
                [f"expected a table of grid settings, got {type(data).__name__}"], source
            )
        if "grid" in data and isinstance(data["grid"], Mapping) and len(data) == 1:
            data = data["grid"]
        unknown = sorted(set(data) - _GRID_KEYS)
        if unknown:
            close = {k: difflib.get_close_matches(k, sorted(_GRID_KEYS), n=1) for k in unknown}
            hints = ", ".join(
                f"{k!r}" + (f" (did you mean {c[0]!r}?)" if c else "") for k, c in close.items()
            )
            raise GridError(
                [f"unknown grid setting(s) {hints}; known: {', '.join(sorted(_GRID_KEYS))}"], source
            )
        if "algorithms" not in data:
            raise GridError(["the grid needs 'algorithms' (a list of optimizer names)"], source)
        try:
            return cls(**dict(data))
        except GridError as e:
            raise GridError(e.problems, source) from None
        except (TypeError, ValueError) as e:
            raise GridError([str(e)], source) from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Grid:
        """Load a grid from a ``.toml`` or ``.yaml`` / ``.yml`` file."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"grid file {str(path)!r} does not exist")
        text = path.read_text(encoding="utf-8")
        suffix = path.suffix.lower()
        if suffix not in (".toml", ".yaml", ".yml"):
            raise ValueError(f"a grid file is .toml, .yaml or .yml, got {path.name!r}")
        try:
            if suffix == ".toml":
                try:
                    import tomllib
                except ImportError:  # Python 3.10
                    import tomli as tomllib  # type: ignore[no-redef]
                data = tomllib.loads(text)
            else:
                import yaml

                data = yaml.safe_load(text)
        except Exception as e:  # the parse errors of either library
            raise ValueError(f"cannot parse grid file {str(path)!r}: {e}") from e
        return cls.from_dict(data, source=str(path))

    @classmethod
    def preset(cls, name: str) -> Grid:
        """A shipped preset: ``paper``, ``quick``, ``smoke`` (see :func:`preset_names`)."""
        return cls.load(preset_path(name))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON/TOML-able); ``Grid.from_dict(g.to_dict())`` gives the same grid."""
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "algorithms": [a.to_dict() for a in self.algorithms],
            "layouts": list(self.layouts),
            "budgets": [int(b) for b in self.budgets],
            "sequences": list(self.sequences),
            "seeds": self.seeds if isinstance(self.seeds, int) else list(self.seeds),
            "seed": int(self.seed),
            "backend": self.backend,
            "model_subject": self.model_subject,
            "protocols": [p.to_dict() for p in self.protocols],
        }
        if self.anytime:
            out["anytime"] = True
        if self.resolution is not None:
            out["resolution"] = list(self.resolution)
        if self.frames is not None:
            out["frames"] = self.frames if isinstance(self.frames, int) else list(self.frames)
        return out

    def replace(self, **changes: Any) -> Grid:
        return dataclasses.replace(self, **changes)

    # ---------------------------------------------------------------- derived values
    def seed_indices(self) -> list[int]:
        if isinstance(self.seeds, int) and not isinstance(self.seeds, bool):
            return list(range(self.seeds))
        return [int(s) for s in self.seeds]

    def frame_range(self) -> tuple[int, int | None] | None:
        """``(start, stop)`` of the frames to track (stop None: to the end), or None (all)."""
        if self.frames is None:
            return None
        if isinstance(self.frames, int) and not isinstance(self.frames, bool):
            return (0, int(self.frames))
        start, stop = self.frames
        return (int(start), None if stop is None else int(stop))

    def frame_slice(self) -> slice | None:
        fr = self.frame_range()
        return None if fr is None else slice(*fr)

    def context(self) -> dict[str, Any]:
        """Settings shared by every run; part of each run's identity."""
        fr = self.frame_range()
        return {
            "seed": int(self.seed),
            "backend": self.backend,
            "resolution": None if self.resolution is None else list(self.resolution),
            "frames": None if fr is None else list(fr),
            "model_subject": self.model_subject,
        }

    def expanded_sequences(self) -> list[tuple[str, str, str]]:
        """[(ref, short name, source)] of every sequence, suites expanded (GridError if not)."""
        index = _suite_index()
        out, problems = [], []
        for entry in self.sequences:
            items, problem = _expand_sequence(entry, index)
            if problem:
                problems.append(problem)
            out.extend(items)
        if problems:
            raise GridError(problems, f"grid {self.name!r}")
        return out

    def runs(self) -> list[RunSpec]:
        """Every run, in a fixed order (protocol, algorithm, layout, budget, sequence, seed)."""
        out = []
        for protocol in self.protocols:
            out += self._runs(protocol)
        return out

    def _runs(self, protocol) -> list[RunSpec]:
        context = self.context()
        proto_json = _canonical_json(protocol.to_dict())
        fr = self.frame_range()
        seqs = self.expanded_sequences()
        out = []
        for algo in self.algorithms:
            for layout in self.layouts:
                for budget in self.budgets:
                    for ref, short, source in seqs:
                        for s in self.seed_indices():
                            coords = {
                                "algorithm": algo.name,
                                "options": algo.options_json,
                                "layout": str(layout),
                                "budget": int(budget),
                                "sequence": ref,
                                "seed": int(s),
                                "protocol": proto_json,
                            }
                            digest = _identity(coords, context)
                            out.append(
                                RunSpec(
                                    run_id=digest.hex()[:16],
                                    algorithm=algo.name,
                                    options=algo.options_json,
                                    layout=str(layout),
                                    budget=int(budget),
                                    sequence=short,
                                    sequence_ref=ref,
                                    source=source,
                                    seed=int(s),
                                    rng_seed=derive_seed(self.seed, digest),
                                    backend=self.backend,
                                    resolution=self.resolution,
                                    frames=fr,
                                    model_subject=self.model_subject,
                                    protocol=protocol.name,
                                    protocol_json=proto_json,
                                )
                            )
        return out

    def size(self) -> dict[str, int]:
        n_seq = len(self.expanded_sequences())
        n = (
            len(self.protocols)
            * len(self.algorithms)
            * len(self.layouts)
            * len(self.budgets)
            * n_seq
            * len(self.seed_indices())
        )
        return {
            "protocols": len(self.protocols),
            "algorithms": len(self.algorithms),
            "layouts": len(self.layouts),
            "budgets": len(self.budgets),
            "sequences": n_seq,
            "seeds": len(self.seed_indices()),
            "runs": n,
        }

    # ---------------------------------------------------------------- validation
    def validate(self) -> Grid:
        """Check everything that can be checked without running; GridError lists all problems."""
        problems: list[str] = []
        problems += self._check_scalars()
        layouts_ok = self._check_layouts(problems)
        try:
            seqs = self.expanded_sequences()
        except GridError as e:
            problems += e.problems
        else:
            shorts: dict[str, str] = {}
            for ref, short, _ in seqs:
                if short in shorts and shorts[short] != ref:
                    problems.append(
                        f"sequences {shorts[short]!r} and {ref!r} share the name {short!r} in the "
                        "results; run them in separate grids"
                    )
                shorts.setdefault(short, ref)
            if not seqs and self.sequences:
                problems.append("the grid's sequences expand to no sequence at all")
        if not self.sequences:
            problems.append("the grid has no sequences")
        problems += self._check_algorithms(layouts_ok)
        if problems:
            raise GridError(problems, f"grid {self.name!r}")
        return self

    def _check_scalars(self) -> list[str]:
        p = []
        if not self.algorithms:
            p.append("the grid has no algorithms")
        names = [(a.name, a.options_json) for a in self.algorithms]
        dups = sorted({f"{n}{o}" for n, o in names if names.count((n, o)) > 1})
        if dups:
            p.append(f"algorithms listed twice with the same options: {dups}")
        if not self.budgets:
            p.append("the grid has no budgets")
        for b in self.budgets:
            if isinstance(b, bool) or not isinstance(b, int | np.integer) or b < 1:
                p.append(f"a budget is an int >= 1 (evaluations per frame), got {b!r}")
        if isinstance(self.seeds, bool):
            p.append(f"seeds is a count or a list of seed indices, got {self.seeds!r}")
        elif isinstance(self.seeds, int):
            if self.seeds < 1:
                p.append(f"seeds (a count) must be >= 1, got {self.seeds}")
        else:
            try:
                idx = [s for s in self.seeds]
            except TypeError:
                idx = None
            if (
                idx is None
                or not idx
                or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in idx)
            ):
                p.append(f"seeds is a count or a non-empty list of ints >= 0, got {self.seeds!r}")
            elif len(set(idx)) != len(idx):
                p.append(f"seed indices listed twice: {idx}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            p.append(f"the grid seed is an int >= 0, got {self.seed!r}")
        if self.resolution is not None and (
            len(self.resolution) != 2
            or not all(isinstance(v, int) and v > 0 for v in self.resolution)
        ):
            p.append(f"resolution is [width, height] in pixels, got {list(self.resolution)!r}")
        fr = self.frames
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

            if self.backend not in backends():
                p.append(
                    f"unknown rendering backend {self.backend!r}; available: {list(backends())}"
                )
        except ImportError as e:  # pragma: no cover - the package is part of mocap_gym
            p.append(f"cannot import the renderers: {e}")
        return p

    def _check_layouts(self, problems: list[str]) -> list[Any]:
        from mocap_gym.body.layouts import get_layout

        ok = []
        if not self.layouts:
            problems.append("the grid has no layouts")
        for name in self.layouts:
            try:
                ok.append(get_layout(name))
            except ValueError as e:
                problems.append(str(e))
        return ok

    def _check_algorithms(self, layouts: Iterable[Any]) -> list[str]:
        """Build each optimizer once per (layout, budget) with its options; collect the errors."""
        import optimizers

        problems: list[str] = []
        layouts = list(layouts)
        budgets = [b for b in self.budgets if isinstance(b, int) and b >= 1]
        for algo in self.algorithms:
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
                    msg = self._try_build(algo, layout, budget)
                    if msg and msg not in seen:
                        seen.add(msg)
                        problems.append(msg)
        return problems

    def _try_build(self, algo: Algorithm, layout, budget: int) -> str | None:
        from mocap_gym.problem import validate_algorithm

        where = f"{algo.name!r} with options {algo.options_json} on the {layout.name}-DOF layout at budget {budget}"
        for protocol in self.protocols:
            try:
                validate_algorithm(algo.name, layout.name, budget, protocol, dict(algo.options))
            except (ValueError, TypeError) as e:
                return f"{where} under protocol {protocol.name!r} cannot be built: {e}"
        return None
