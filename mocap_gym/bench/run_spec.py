"""The data of a grid's runs: :class:`Algorithm`, :class:`RunSpec` and the run identity.

**Run identity.** A run is (protocol, algorithm, options, layout, budget, sequence, seed index). Its
``run_id`` is a stable hash (SHA-256, 16 hex digits) of these coordinates and of the context;
its RNG seed is ``SeedSequence(grid_seed, spawn_key=<8 words of the same hash>)`` reduced to a
63-bit int, so every run's result is the same whatever the executor, the worker count or the
order of execution. The ``seed`` column of the results is the seed *index* (0..n−1), shared by
every algorithm and layout of a problem, which is what the paired statistics need (the
problem of :mod:`mocap_gym.bench.aggregate` is (layout, budget, sequence, seed)); the derived RNG
seed is stored as ``rng_seed``.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "FORMAT_VERSION",
    "HIER_PREFIX",
    "Algorithm",
    "GridError",
    "RunSpec",
    "canonical_json",
    "derive_seed",
    "run_identity",
]

#: Version of the run identity and results layout. A results folder written with another
#: version is refused (see :func:`mocap_gym.bench.results_folder.check_results_dir`).
FORMAT_VERSION = 2  # 2: the protocol is part of every run's identity

HIER_PREFIX = "h-"  # an algorithm named "h-<optimizer>" is the hierarchical variant


class GridError(ValueError):
    """A grid that cannot run; ``problems`` lists every reason found."""

    def __init__(self, problems: list[str], source: str = "grid") -> None:
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{source} is not valid ({len(self.problems)} problem(s)):\n{lines}")


def canonical_json(obj: Any) -> str:
    """``obj`` as JSON with sorted keys and no spaces: the same data, the same text."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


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
        return canonical_json(dict(self.options))

    @classmethod
    def parse(cls, entry: Any) -> Algorithm:
        if isinstance(entry, Algorithm):
            return entry
        if isinstance(entry, str):
            return cls(entry, {})
        if isinstance(entry, Mapping):
            extra = sorted(set(entry) - {"name", "options"})
            if "name" not in entry or extra or not isinstance(entry["name"], str):
                raise ValueError(
                    "an algorithm is a name or a table {name (a string), options}, got "
                    f"{dict(entry)!r}"
                )
            options = entry.get("options") or {}
            if not isinstance(options, Mapping):
                raise ValueError(f"options of {entry['name']!r} must be a table, got {options!r}")
            return cls(entry["name"], dict(options))
        raise ValueError(f"an algorithm is a name or a table {{name, options}}, got {entry!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "options": dict(self.options)}


@dataclass(frozen=True)
class RunSpec:
    """One run of a grid: everything a worker needs, picklable, no live objects.

    ``sequence`` is the short name written in the results, ``sequence_ref`` the grid's
    reference to it, ``source`` how a worker loads it (:func:`mocap_gym.datasets.resolver.load_source`); ``seed`` the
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
        return Algorithm(self.algorithm).hierarchical

    @property
    def optimizer(self) -> str:
        """The registry name given to the tracker (without the ``h-`` prefix)."""
        return Algorithm(self.algorithm).optimizer

    def label(self) -> str:
        opts = "" if self.options == "{}" else self.options
        return (
            f"{self.algorithm}{opts} {self.layout}DOF b{self.budget} {self.sequence} "
            f"seed {self.seed}"
        )


def run_identity(coords: Mapping[str, Any], context: Mapping[str, Any]) -> bytes:
    payload = {"format": FORMAT_VERSION, "run": dict(coords), "context": dict(context)}
    return hashlib.sha256(canonical_json(payload).encode()).digest()


def derive_seed(grid_seed: int, digest: bytes) -> int:
    """The RNG seed of a run: ``SeedSequence(grid_seed, spawn_key=<digest words>)`` → 63 bits."""
    words = tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4))
    ss = np.random.SeedSequence(int(grid_seed), spawn_key=words)
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
