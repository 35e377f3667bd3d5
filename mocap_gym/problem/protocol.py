"""The tracking protocol as data: every per-frame choice the paper leaves open, made explicit.

The paper (§3.3, §4, §5) fixes the fitness (eq. 4–5), the budgets and the algorithms' parameters,
but not how each algorithm's first population is spread around the previous estimate, how the
box boundary is handled, what a frame's estimate is, whether an estimate may fit worse than the
frame's start pose, what a translation's search radius is, or whether state carries over from
frame to frame. These choices decide a large part of the results (see ``docs/protocols.md``), so a
:class:`Protocol` holds them, and every result row names the protocol it was measured under.

A protocol is frozen data with a TOML form (``Protocol.from_toml`` / :func:`load_protocol`)::

    name = "mine"
    rotation_radius = 0.5       # rad: the search box half-width of every rotation
    translation_radius = 100.0  # mm: ... of every root translation
    fitness = "silhouette"      # eq. 4-5, or "xor" (differing pixels / image area)
    elitism = "all"             # "none" | "hierarchical" | "all"
    elitism_cost = "budget"     # "free" | "budget"
    carry = "none"              # "none" | "apf" | "all"
    split = "even"              # "even" | "dof" | "adaptive"
    prediction = "none"         # "none" | "root" | "all"
    prediction_damping = 0.5
    prediction_window = 4       # frames the velocity is fitted over

    [rules.default]             # every optimizer family, unless overridden below
    init = "gaussian"           # "default" | "gaussian" | "uniform"
    spread = 0.25               # radius units, or {rotation = rad, translation = mm}
    boundary = "clip"           # "clip" | "reflect" | "none"
    estimate = "best"           # "best" | "mean" | "recommend"
    step_keep = "if_not_worse"  # hierarchical steps: "if_not_worse" | "if_better" | "always"

    [rules.cmaes]               # overrides for one family (apf, cmaes, de, pso, random, nevergrad)
    options = { popsize = 12 }  # extra optimizer options

The named protocols (:data:`PROTOCOLS`, :func:`get_protocol`):

``paper``
    The behaviour this project had before protocols were data, exactly: 0.5 rad / 100 mm radii,
    every algorithm's own first population (CMA-ES σ(0) = one radius, DE and PSO uniform over the
    whole box, APF a Gaussian cloud of half a radius), clipping at the box, the optimizer's own
    recommendation as the estimate, and hierarchical steps kept only if they do not worsen the
    frame's best, seeded with the start pose's fitness at no cost to the budget.
``mmocap``
    The authors' public C++ code (``eyeguas/mmocap``), as far as its code shows: see
    :data:`MMOCAP` for each reading.
``fair``
    One rule for every algorithm: the same Gaussian first population around the start pose with
    the same spread, the same clipping, the same estimate (the best pose evaluated) and the same
    start-pose elitism for holistic and hierarchical strategies, paid for within the budget.
    The spread comes from a sweep on the procedural suite (``docs/protocols.md``).
``aided``
    ``fair`` plus the tracking aid that helped every algorithm on the procedural suite: motion
    prediction of the root translation (see :data:`AIDED`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

from mocap_gym.body.layouts import PSAPF_PARTITION_SETS
from mocap_gym.fitness import FITNESS

__all__ = [
    "FAMILIES",
    "PROTOCOLS",
    "Protocol",
    "SearchRules",
    "family_of",
    "get_protocol",
    "load_protocol",
    "protocol_differences",
    "protocol_names",
    "resolve_protocol",
]

#: Optimizer families a protocol can give rules to; ``default`` covers the rest.
FAMILIES = ("default", "apf", "cmaes", "de", "pso", "random", "nevergrad")
_FAMILY_OF = {
    "apf": "apf",
    "psapf": "apf",
    "cmaes": "cmaes",
    "de": "de",
    "de-rand-1-bin": "de",
    "pso": "pso",
    "random": "random",
}

INITS = ("default", "gaussian", "uniform")
BOUNDARIES = ("clip", "reflect", "none")
ESTIMATES = ("best", "mean", "recommend")
STEP_KEEPS = ("if_not_worse", "if_better", "always")
FITNESSES = tuple(FITNESS)  # the kinds mocap_gym.fitness defines
ELITISMS = ("none", "hierarchical", "all")
ELITISM_COSTS = ("free", "budget")
CARRIES = ("none", "apf", "all")
SPLITS = ("even", "dof", "adaptive")
PREDICTIONS = ("none", "root", "all")
STEP_ESTIMATES = ("best", "mean", "recommend")
PARTITION_SETS = tuple(PSAPF_PARTITION_SETS)
#: families whose rules may name a PSAPF partition set (``default`` stands for ``apf`` when the
#: protocol gives ``apf`` no rules of its own)
_PARTITIONED = ("default", "apf")
#: rule fields that :meth:`SearchRules.to_dict` leaves out while None, so that protocols which do
#: not set them keep the data (and the run identities) they had before the fields existed
_OPTIONAL_RULES = ("step_estimate", "partitions")


def family_of(optimizer: str) -> str:
    """The protocol family of a zoo name (``"h-"`` stripped): ``psapf`` → ``apf``, ``ng:X`` →
    ``nevergrad``, an unknown (e.g. user-registered) name → ``default``."""
    base = optimizer[2:] if optimizer.startswith("h-") else optimizer
    if base.startswith("ng:"):
        return "nevergrad"
    return _FAMILY_OF.get(base, "default")


def _bad(where: str, expected: str, got: Any) -> ValueError:
    return ValueError(f"protocol {where}: expected {expected}, got {got!r}")


def _choice(where: str, value: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise _bad(where, "one of " + ", ".join(map(repr, allowed)), value)
    return value


def _positive(where: str, value: Any, *, allow_zero: bool = False) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if ok:
        value = float(value)
        ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise _bad(where, "a finite number " + (">= 0" if allow_zero else "> 0"), value)
    return value


def _spread(where: str, value: Any) -> float | Mapping[str, float] | None:
    if value is None:
        return None
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - {"rotation", "translation"})
        if unknown or set(value) != {"rotation", "translation"}:
            raise _bad(
                where, "a number (radius units) or {rotation = rad, translation = mm}", value
            )
        return MappingProxyType(
            {k: _positive(f"{where}.{k}", value[k]) for k in ("rotation", "translation")}
        )
    return _positive(where, value)


@dataclasses.dataclass(frozen=True)
class SearchRules:
    """How one optimizer family searches a frame (all fields validated).

    Attributes:
        init: the first population / cloud / search distribution around the start pose:
            ``"default"`` (the algorithm's own, see each optimizer's docstring), ``"gaussian"``
            (start + spread·N(0, 1); CMA-ES: σ(0) = spread) or ``"uniform"`` (start ±
            spread, intersected with the box).
        spread: the spread of ``init`` in radius units (1 = the search radius), or absolute
            ``{"rotation": rad, "translation": mm}``; None with ``init="default"``.
        boundary: ``"clip"`` into the box, ``"reflect"`` at its walls, or ``"none"``
            (unbounded: the box only scales the sampling).
        estimate: the frame's estimate: ``"best"`` (the best pose evaluated in the frame),
            ``"mean"`` (the search distribution's centre at the end) or ``"recommend"`` (the
            optimizer's own recommendation).
        step_keep: hierarchical steps: keep a step's result ``"if_not_worse"`` than the frame's
            best so far, only ``"if_better"``, or ``"always"``.
        options: further optimizer options (names of :func:`optimizers.options_of`).
        step_estimate: what a hierarchical step installs: ``"best"`` (its best evaluated
            point), ``"mean"`` (its distribution's centre) or ``"recommend"`` (its optimizer's
            recommendation); None (default): ``"mean"`` if ``estimate`` is, else ``"best"``.
        partitions: PSAPF's partition set, a name of :data:`PARTITION_SETS` (``"hierarchy"``:
            the algorithm's hierarchy; ``"mmocap"``: the authors' code's); None (default): the
            hierarchy. Only in the ``apf`` (or ``default``) rules.
    """

    init: str = "default"
    spread: float | Mapping[str, float] | None = None
    boundary: str = "clip"
    estimate: str = "recommend"
    step_keep: str = "if_not_worse"
    options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    step_estimate: str | None = None
    partitions: str | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.step_estimate is not None:
            _choice("rules.step_estimate", self.step_estimate, STEP_ESTIMATES)
        if self.partitions is not None:
            _choice("rules.partitions (a PSAPF partition set)", self.partitions, PARTITION_SETS)
        set_(self, "init", _choice("rules.init", self.init, INITS))
        set_(self, "spread", _spread("rules.spread", self.spread))
        if self.init != "default" and self.spread is None:
            raise _bad("rules.spread", f"a spread for init={self.init!r}", None)
        set_(self, "boundary", _choice("rules.boundary", self.boundary, BOUNDARIES))
        set_(self, "estimate", _choice("rules.estimate", self.estimate, ESTIMATES))
        set_(self, "step_keep", _choice("rules.step_keep", self.step_keep, STEP_KEEPS))
        if not isinstance(self.options, Mapping) or not all(
            isinstance(k, str) for k in self.options
        ):
            raise _bad("rules.options", "a table of option names to values", self.options)
        set_(self, "options", MappingProxyType(dict(self.options)))

    def __reduce__(self):  # the read-only mappings inside do not pickle; plain data does
        return (_rules_from_dict, (self.to_dict(),))

    def to_dict(self) -> dict[str, Any]:
        spread = dict(self.spread) if isinstance(self.spread, Mapping) else self.spread
        return {
            "init": self.init,
            "spread": spread,
            "boundary": self.boundary,
            "estimate": self.estimate,
            "step_keep": self.step_keep,
            "options": dict(self.options),
            **{k: getattr(self, k) for k in _OPTIONAL_RULES if getattr(self, k) is not None},
        }


_RULE_KEYS = tuple(f.name for f in dataclasses.fields(SearchRules))


def _rules_from_dict(data: dict[str, Any]) -> SearchRules:
    return SearchRules(**data)


@dataclasses.dataclass(frozen=True)
class Protocol:
    """Every per-frame choice of a tracking run (see the module docstring for each field).

    Attributes:
        name, description: how the protocol is named in results and reports.
        rotation_radius: rad, the search box half-width of every rotation (paper §3.3: 0.5).
        translation_radius: mm, that of every root translation (the paper gives none).
        fitness: ``"silhouette"`` (eq. 4–5) or ``"xor"`` (differing pixels / image area,
            averaged over the cameras: the authors' code).
        geometry: the tracking model's geometry (a name of the renderer's ``GEOMETRIES``).
        elitism: ``"none"``; ``"hierarchical"`` (a hierarchical step is judged against the
            frame's best, seeded with the start pose's fitness); ``"all"`` (that, and no frame's
            estimate fits worse than its start pose, for every strategy).
        elitism_cost: ``"free"`` (the start pose's fitness, and an unevaluated estimate's, are
            computed outside the budget) or ``"budget"`` (each costs one evaluation of it).
        carry: state carried from frame to frame: ``"none"``, ``"apf"`` (particles and weights
            of APF/PSAPF, the paper's Fig. 3) or ``"all"`` (every optimizer that can warm-start).
        split: hierarchical budget split: ``"even"``, ``"dof"`` (by block size) or
            ``"adaptive"`` (a step that stops early hands its budget on).
        prediction: the start pose of frame t: ``"none"`` (frame t−1's estimate), ``"root"``
            or ``"all"`` (plus ``prediction_damping`` × the last velocity of the root
            translation, or of every DOF).
        prediction_damping: the velocity factor of ``prediction``, in [0, 1].
        prediction_window: the velocity is the least-squares slope of the last
            ``prediction_window`` estimates (2: their difference, constant velocity; more frames
            average out the estimates' jitter).
        rules: family → :class:`SearchRules`; ``"default"`` applies to families not listed.
    """

    name: str
    description: str = ""
    rotation_radius: float = 0.5
    translation_radius: float = 100.0
    fitness: str = "silhouette"
    geometry: str = "parts"
    elitism: str = "hierarchical"
    elitism_cost: str = "free"
    carry: str = "none"
    split: str = "even"
    prediction: str = "none"
    prediction_damping: float = 1.0
    prediction_window: int = 2
    rules: Mapping[str, SearchRules] = dataclasses.field(
        default_factory=lambda: {"default": SearchRules()}
    )

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.name, str) or not self.name.strip():
            raise _bad("name", "a non-empty string", self.name)
        if not isinstance(self.description, str):
            raise _bad("description", "a string", self.description)
        set_(self, "rotation_radius", _positive("rotation_radius", self.rotation_radius))
        set_(self, "translation_radius", _positive("translation_radius", self.translation_radius))
        set_(self, "fitness", _choice("fitness", self.fitness, FITNESSES))
        if not isinstance(self.geometry, str) or not self.geometry:
            raise _bad("geometry", "a tracking-model geometry name such as 'parts'", self.geometry)
        set_(self, "elitism", _choice("elitism", self.elitism, ELITISMS))
        set_(self, "elitism_cost", _choice("elitism_cost", self.elitism_cost, ELITISM_COSTS))
        set_(self, "carry", _choice("carry", self.carry, CARRIES))
        set_(self, "split", _choice("split", self.split, SPLITS))
        set_(self, "prediction", _choice("prediction", self.prediction, PREDICTIONS))
        d = _positive("prediction_damping", self.prediction_damping, allow_zero=True)
        if d > 1:
            raise _bad("prediction_damping", "a number in [0, 1]", d)
        set_(self, "prediction_damping", d)
        w = self.prediction_window
        if isinstance(w, bool) or not isinstance(w, int) or not 2 <= w <= 100:
            raise _bad("prediction_window", "an int in [2, 100] (frames)", w)
        if not isinstance(self.rules, Mapping):
            raise _bad("rules", "a table of family -> rules", self.rules)
        rules: dict[str, SearchRules] = {}
        for fam, r in self.rules.items():
            if fam not in FAMILIES:
                raise _bad("rules", "families among " + ", ".join(FAMILIES), fam)
            if not isinstance(r, SearchRules):
                raise _bad(f"rules.{fam}", "SearchRules", r)
            if r.partitions is not None and fam not in _PARTITIONED:
                raise ValueError(
                    f"protocol rules.{fam}.partitions: a PSAPF partition set applies to the "
                    f"apf family only (rules.apf or rules.default), not to {fam!r}"
                )
            rules[fam] = r
        rules.setdefault("default", SearchRules())
        set_(self, "rules", MappingProxyType(rules))

    def __reduce__(self):  # the read-only mappings inside do not pickle; plain data does
        return (Protocol.from_dict, (self.to_dict(),))

    # ----------------------------------------------------------------------------- queries
    def rules_for(self, optimizer: str) -> SearchRules:
        """The :class:`SearchRules` of a zoo name (its family's, else the default)."""
        fam = family_of(optimizer)
        return self.rules.get(fam, self.rules["default"])

    def rules_for_family(self, family: str) -> SearchRules:
        """The :class:`SearchRules` a family gets (its own, else the default)."""
        return self.rules.get(family, self.rules["default"])

    # ----------------------------------------------------------------------------- forms
    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON/TOML-able), the inverse of :meth:`from_dict`."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = {k: r.to_dict() for k, r in v.items()} if f.name == "rules" else v
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "protocol") -> Protocol:
        """Build from plain data; unknown keys, wrong types and bad values are ValueErrors."""
        if not isinstance(data, Mapping):
            raise ValueError(f"{source}: expected a table of protocol settings, got {data!r}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(
                f"{source}: unknown protocol key(s) {unknown}; expected among {sorted(known)}"
            )
        kwargs = dict(data)
        if "rules" in kwargs:
            raw = kwargs["rules"]
            if not isinstance(raw, Mapping):
                raise _bad("rules", "a table of family -> rules", raw)
            rules = {}
            for fam, r in raw.items():
                if not isinstance(r, Mapping):
                    raise _bad(f"rules.{fam}", "a table of rules", r)
                bad = sorted(set(r) - set(_RULE_KEYS))
                if bad:
                    raise ValueError(
                        f"{source}: unknown key(s) {bad} in rules.{fam}; expected among "
                        f"{list(_RULE_KEYS)}"
                    )
                rules[fam] = SearchRules(**r)
            kwargs["rules"] = rules
        if "name" not in kwargs:
            raise ValueError(f"{source}: a protocol needs a name")
        try:
            return cls(**kwargs)
        except ValueError as err:
            raise ValueError(f"{source}: {err}") from None

    @classmethod
    def from_toml(cls, text: str, source: str = "protocol TOML") -> Protocol:
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            import tomli as tomllib  # type: ignore[no-redef]
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise ValueError(f"{source} is not valid TOML: {err}") from None
        return cls.from_dict(data, source)

    def replace(self, **changes: Any) -> Protocol:
        return dataclasses.replace(self, **changes)


def load_protocol(path: str | Path) -> Protocol:
    """A protocol from a TOML file."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"protocol file {str(p)!r} does not exist")
    return Protocol.from_toml(p.read_text(encoding="utf-8"), source=f"protocol file {p}")


# ------------------------------------------------------------------------------- named protocols
PAPER = Protocol(
    name="paper",
    description=(
        "this project's original reading of the paper: radii 0.5 rad / 100 mm, each algorithm's "
        "own first population (CMA-ES sigma0 = one radius), clipping, the optimizer's "
        "recommendation, hierarchical steps kept if not worse than the start pose (free)"
    ),
    elitism="hierarchical",
    elitism_cost="free",
    rules={
        "default": SearchRules(),
        # "the step size ... (search radius) has been the only parameter value provided"
        # (paper §5.2): sigma(0) = 0.5 rad = one search radius
        "cmaes": SearchRules(init="gaussian", spread=1.0),
    },
)

#: The authors' code (``utils/gummocap_test_humantracker.cpp`` and the trackers under
#: ``src/algorithms``), read for facts (``docs/protocols.md`` cites each file). Its defaults: one
#: search radius for every coordinate, 0.05 (rad and m: so 0.05 rad and 50 mm); CMA-ES σ = 0.01
#: absolute (= 0.2 radius), H-CMAES installing each step's best evaluated point; PSO vmax 0.025
#: absolute = 0.5 radius = 0.25 of the box width (our ``vmax`` unit), positions previous +
#: radius·N(0, 1), H-PSO reporting the pose after the six steps; DE uniform in the box, walls
#: reflect, exponential crossover, integer ``nass`` mating, strict replacement, the last
#: generation not merged, H-DE reporting the pose after the six steps; APF particles carried
#: over, first layer diffused by 2° / 10 mm, β = 1 then the lagged step search, capped-moment
#: diffusion; PSAPF's own six partitions; fitness XOR.
MMOCAP = Protocol(
    name="mmocap",
    description=(
        "the authors' C++ code (eyeguas/mmocap): one radius 0.05 (rad, m) for every coordinate, "
        "CMA-ES sigma 0.01 unbounded with the final mean as estimate (H-CMAES: each step's best), "
        "PSO previous + radius N(0,1) unbounded with vmax 0.025, DE uniform in the box with "
        "reflection, exponential crossover, nass mating and strict replacement, H-DE and H-PSO "
        "reporting the pose after the six steps, APF particles carried over (2 deg / 10 mm first "
        "diffusion, lagged beta search, capped-moment diffusion), PSAPF's own partitions, no "
        "start-pose elitism, XOR fitness"
    ),
    rotation_radius=0.05,
    translation_radius=50.0,
    fitness="xor",
    elitism="none",
    elitism_cost="free",
    carry="apf",
    split="even",
    rules={
        "default": SearchRules(step_keep="always"),
        "cmaes": SearchRules(
            init="gaussian",
            spread=0.2,
            boundary="none",
            estimate="mean",
            step_keep="if_better",
            step_estimate="best",
        ),
        "pso": SearchRules(
            init="gaussian",
            spread=1.0,
            boundary="none",
            estimate="recommend",
            step_keep="always",
            options={"vmax": 0.25},
        ),
        "de": SearchRules(
            init="uniform",
            spread=1.0,
            boundary="reflect",
            estimate="recommend",
            step_keep="always",
            step_estimate="recommend",
            options={
                "crossover": "exponential",
                "mating": "nass",
                "replacement": "better",
                "last_generation": "discard",
            },
        ),
        "apf": SearchRules(
            init="gaussian",
            spread={"rotation": math.radians(2.0), "translation": 10.0},
            boundary="none",
            estimate="mean",
            step_keep="always",
            options={"beta_rule": "lagged_search", "diffusion": "capped_moments", "moment_dim": 51},
            partitions="mmocap",
        ),
    },
)

#: The spread of ``fair`` (radius units), from the sweep in ``docs/protocols.md``.
FAIR_SPREAD = 0.1

FAIR = Protocol(
    name="fair",
    description=(
        "one rule for every algorithm: Gaussian first population around the start pose "
        f"(spread {FAIR_SPREAD} radius), clipping, the best pose evaluated as the estimate, and "
        "no estimate worse than the start pose, for holistic and hierarchical strategies alike "
        "(the start pose's evaluation paid from the budget); radii 0.5 rad / 100 mm"
    ),
    elitism="all",
    elitism_cost="budget",
    rules={"default": SearchRules(init="gaussian", spread=FAIR_SPREAD, estimate="best")},
)

#: ``fair`` plus the tracking aid that helped every algorithm of the ablation on the procedural
#: suite (``docs/protocols.md``): the start pose of frame t is the last estimate plus half the
#: root translation's velocity fitted over the last 4 estimates. Carrying optimizer state over
#: and the adaptive hierarchy split made most algorithms worse there, so ``aided`` leaves them off.
AIDED = FAIR.replace(
    name="aided",
    description="fair plus motion prediction: each frame starts at the last estimate plus half "
    "the root translation's velocity fitted over the last 4 estimates (the aid that helped every "
    "algorithm on the procedural suite; state carry-over and the adaptive split did not)",
    prediction="root",
    prediction_damping=0.5,
    prediction_window=4,
)

PROTOCOLS: Mapping[str, Protocol] = MappingProxyType(
    {p.name: p for p in (PAPER, MMOCAP, FAIR, AIDED)}
)
DEFAULT_PROTOCOL = "fair"


def protocol_names() -> list[str]:
    return list(PROTOCOLS)


def get_protocol(name: str) -> Protocol:
    """A named protocol; an unknown name is a ValueError listing the known ones."""
    if not isinstance(name, str) or name not in PROTOCOLS:
        raise ValueError(
            f"unknown protocol {name!r}; expected one of {', '.join(PROTOCOLS)} "
            "(or a Protocol, or the path of a protocol TOML file)"
        )
    return PROTOCOLS[name]


def resolve_protocol(protocol: str | Protocol | Mapping[str, Any] | None) -> Protocol:
    """A :class:`Protocol` from itself, a name, a ``.toml`` path, plain data, or None (the
    default, :data:`DEFAULT_PROTOCOL`)."""
    if protocol is None:
        return PROTOCOLS[DEFAULT_PROTOCOL]
    if isinstance(protocol, Protocol):
        return protocol
    if isinstance(protocol, Mapping):
        return Protocol.from_dict(protocol)
    if isinstance(protocol, str | Path):
        s = str(protocol)
        if s in PROTOCOLS:
            return PROTOCOLS[s]
        if s.endswith(".toml"):
            return load_protocol(s)
        return get_protocol(s)
    raise ValueError(
        f"protocol must be a name, a Protocol, a TOML path or a table, got {type(protocol).__name__}"
    )


def _flat(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in data.items():
        if isinstance(v, Mapping) and v:
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def protocol_differences(a: Protocol, b: Protocol) -> list[str]:
    """The choices in which two protocols differ, one ``"key: a's value → b's value"`` per
    choice (name and description left out; a family's rules that one protocol does not give
    read as its ``default`` rules, which is what they are)."""
    da, db = a.to_dict(), b.to_dict()
    for d, p in ((da, a), (db, b)):
        for fam in set(da["rules"]) | set(db["rules"]):
            d["rules"].setdefault(fam, p.rules_for_family(fam).to_dict())
    fa, fb = _flat(da), _flat(db)
    skip = {"name", "description"}
    keys = [k for k in dict.fromkeys([*fa, *fb]) if k not in skip]
    return [f"{k}: {fa.get(k)!r} → {fb.get(k)!r}" for k in keys if fa.get(k) != fb.get(k)]
