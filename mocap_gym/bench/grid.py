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
**Run identity** and the run data: :mod:`mocap_gym.bench.run_spec`; the checks of
:meth:`Grid.validate`: :mod:`mocap_gym.bench.grid_checks`.


**Custom sequences.** :func:`mocap_gym.datasets.resolver.register_sequence` adds a name →
factory for this process; factories that are module-level functions travel to worker processes
by their ``module:qualname`` (a lambda or a local function works with the serial executor
only).
"""

from __future__ import annotations

import dataclasses
import difflib
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mocap_gym.bench import grid_checks
from mocap_gym.bench.preset_files import preset_path
from mocap_gym.bench.run_spec import (
    Algorithm,
    GridError,
    RunSpec,
    derive_seed,
)
from mocap_gym.bench.run_spec import canonical_json as _canonical_json
from mocap_gym.bench.run_spec import run_identity as _identity
from mocap_gym.datasets.resolver import expand_sequence as _expand_sequence
from mocap_gym.datasets.resolver import suite_index as _suite_index
from mocap_gym.problem.protocol import DEFAULT_PROTOCOL

__all__ = ["Grid"]

_GRID_KEYS = {
    "protocols",
    "anytime",
    "paired_seeds",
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
    paired_seeds     bool                     false           runs differing only in protocol share their rng seed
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
    #: Common random numbers across protocols: a run's rng seed leaves the protocol out of its
    #: derivation, so runs that differ only in their protocol start from the same generator and
    #: a protocol comparison is paired on the seed as well as on the problem (an ablation's
    #: differences are then the protocol's, not the draw's). Part of the run identity.
    paired_seeds: bool = False
    name: str = "custom"
    description: str = ""

    def __post_init__(self) -> None:
        from mocap_gym.problem import Protocol, resolve_protocol

        type_problems = grid_checks.check_field_types(
            {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        )
        if type_problems:
            raise GridError(type_problems)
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
        if self.paired_seeds:
            out["paired_seeds"] = True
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
        out = {
            "seed": int(self.seed),
            "backend": self.backend,
            "resolution": None if self.resolution is None else list(self.resolution),
            "frames": None if fr is None else list(fr),
            "model_subject": self.model_subject,
        }
        if self.paired_seeds:  # absent otherwise: earlier runs keep their identities
            out["paired_seeds"] = True
        return out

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
                            seed_digest = (
                                _identity({**coords, "protocol": None}, context)
                                if self.paired_seeds
                                else digest
                            )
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
                                    rng_seed=derive_seed(self.seed, seed_digest),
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
        """Check everything that can be checked without running; GridError lists all problems.

        The checks are those of :mod:`mocap_gym.bench.grid_checks`.
        """
        problems: list[str] = []
        problems += grid_checks.check_scalars(self)
        layouts_ok = grid_checks.check_layouts(self, problems)
        try:
            seqs = self.expanded_sequences()
        except GridError as e:
            problems += e.problems
        else:
            problems += grid_checks.check_sequence_names(seqs)
            if not seqs and self.sequences:
                problems.append("the grid's sequences expand to no sequence at all")
        if not self.sequences:
            problems.append("the grid has no sequences")
        problems += grid_checks.check_algorithms(self, layouts_ok)
        if problems:
            raise GridError(problems, f"grid {self.name!r}")
        return self
