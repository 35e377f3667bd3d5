"""The registry of the zoo: ``make(name, ...)``, ``names()``, ``register(cls)``.

Built-in names: ``apf``, ``psapf``, ``cmaes``, ``de``, ``de-rand-1-bin``, ``pso``, ``random``;
``ng:<Name>`` for any nevergrad optimizer (see :mod:`optimizers.nevergrad_adapter`); third-party
optimizers are found through the entry-point group ``mocap_gym.optimizers`` (entry-point name =
registry name, value = an :class:`~optimizers.optimizer.Optimizer` subclass or a factory taking the
same keywords), or registered at run time with :func:`register`.

Options every built-in optimizer accepts besides its own (see :mod:`optimizers.optimizer`):
``boundary`` (``"clip"`` / ``"reflect"`` / ``"none"``), ``warm_start`` (a
:class:`~optimizers.warm.WarmState`), and for the population-based ones ``init`` / ``spread0``.

Hierarchical variants (H-X) are not separate names: pass ``hierarchy=blocks`` (and optionally
``split=``, ``keep=``, ``step_estimate=``, ``patience=``, ``f0=``) to :func:`make`, e.g.
``make("cmaes", dim=39, budget=500, hierarchy=[[0, 1, 2, 3, 4, 5], [6, 7, 8], ...])``; every
name works both ways (:mod:`optimizers.hierarchical`).
"""

from __future__ import annotations

import difflib
import functools
import inspect
from collections.abc import Callable, Sequence
from importlib.metadata import entry_points
from typing import Any

from optimizers import hierarchical
from optimizers.checks import RngLike
from optimizers.hierarchical import Hierarchical
from optimizers.optimizer import Optimizer

__all__ = ["ENTRY_POINT_GROUP", "make", "names", "options_of", "register"]

ENTRY_POINT_GROUP = "mocap_gym.optimizers"
_COMMON = ("dim", "lower", "upper", "budget", "rng", "x0")
_REGISTRY: dict[str, Callable[..., Optimizer]] = {}
_ENTRY_POINTS_LOADED = False


def register(name: str | type[Optimizer], cls: Callable[..., Optimizer] | None = None) -> None:
    """Register an optimizer class (or factory); a name clash is a ValueError.

    ``register(cls)`` reads the name from ``cls.name``; ``register(name, cls)`` (a factory, or a
    class under another name) names it explicitly. ``cls`` is called as ``cls(lower=...,
    upper=..., budget=..., rng=..., x0=..., **options)``.
    """
    if cls is None:
        if not (isinstance(name, type) and issubclass(name, Optimizer)):
            raise ValueError(
                f"register(cls) needs an Optimizer subclass with a name, got {name!r}; "
                "use register(name, factory) for factories"
            )
        cls, name = name, name.name
    if not isinstance(name, str) or not name or name.startswith("ng:") or ":" in name:
        raise ValueError(f"an optimizer name is a non-empty string without ':', got {name!r}")
    if not callable(cls):
        raise ValueError(f"register({name!r}, ...) needs an Optimizer class or factory")
    if name in _REGISTRY:
        raise ValueError(
            f"optimizer name {name!r} is already registered (by {_REGISTRY[name]!r}); "
            "choose another name"
        )
    _REGISTRY[name] = cls


def _load_entry_points() -> None:
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    _ENTRY_POINTS_LOADED = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if _REGISTRY.get(ep.name) is not None:
            raise ValueError(
                f"entry point {ep.value!r} of group {ENTRY_POINT_GROUP!r} uses the name "
                f"{ep.name!r}, which is already registered; rename it"
            )
        register(ep.name, ep.load())


def names(*, nevergrad: bool = False) -> list[str]:
    """Sorted registry names; ``nevergrad=True`` adds every ``ng:<Name>`` that builds with
    default options (each tried once on a tiny problem, cached per process; see
    :func:`optimizers.nevergrad_adapter.buildable_nevergrad_names`)."""
    _load_entry_points()
    out = sorted(_REGISTRY)
    if nevergrad:
        from optimizers.nevergrad_adapter import buildable_nevergrad_names

        out += [f"ng:{n}" for n in buildable_nevergrad_names()]
    return out


def options_of(name: str) -> list[str] | None:
    """Accepted option names of ``name`` (``None``: any keyword is accepted).

    For an :class:`~optimizers.optimizer.Optimizer` subclass: the keywords of its ``__init__`` and of
    its bases' (``boundary``, ``warm_start``, ...) as long as each passes ``**kwargs`` on.
    """
    factory, extra = _resolve(name)
    accepted = _accepted_options(factory, tuple(extra))
    return None if accepted is None else list(accepted)


@functools.lru_cache(maxsize=256)
def _accepted_options(
    factory: Callable[..., Any], extra: tuple[str, ...]
) -> tuple[str, ...] | None:
    """:func:`options_of` for a factory (its signatures read once: every build asks)."""
    accepted = list(extra)
    is_opt = inspect.isclass(factory) and issubclass(factory, Optimizer)
    targets = [k.__init__ for k in factory.__mro__ if "__init__" in vars(k)] if is_opt else []
    for target in targets or [factory]:
        more = False
        for p in inspect.signature(target).parameters.values():
            if p.kind is inspect.Parameter.VAR_KEYWORD:
                if not is_opt:
                    return None
                more = True
                continue
            keyword = p.kind in (
                inspect.Parameter.KEYWORD_ONLY,
                inspect.Parameter.POSITIONAL_OR_KEYWORD,
            )
            if keyword and p.name not in (*_COMMON, "self", "optimizer"):
                accepted.append(p.name)
        if not more:
            break
    return tuple(sorted(set(accepted)))


def _resolve(name: str) -> tuple[Callable[..., Any], tuple[str, ...]]:
    """``(factory, extra accepted option names)``; ValueError with close matches if unknown."""
    if not isinstance(name, str):
        raise ValueError(f"an optimizer name is a string, got {name!r}")
    if name.startswith("ng:"):
        from optimizers.nevergrad_adapter import (
            NevergradOptimizer,
            nevergrad_factory,
            nevergrad_names,
        )

        try:
            fam, takes_options = nevergrad_factory(name[3:])
        except ValueError:
            close = difflib.get_close_matches(name[3:], nevergrad_names(), n=5, cutoff=0.6)
            hint = ", ".join(f"ng:{c}" for c in close) or "none"
            raise ValueError(
                f"unknown nevergrad optimizer {name!r}; close matches: {hint} "
                "(names(nevergrad=True) lists them all)"
            ) from None
        extra: tuple[str, ...] = ()
        if takes_options:
            extra = tuple(
                p
                for p in inspect.signature(fam.__init__).parameters
                if p not in ("self", "args", "kwargs")
            )
        return NevergradOptimizer, extra
    if name not in _REGISTRY:
        _load_entry_points()
    if name not in _REGISTRY:
        close = difflib.get_close_matches(name, names(), n=5, cutoff=0.5)
        raise ValueError(
            f"unknown optimizer {name!r}; close matches: {', '.join(close) or 'none'}. "
            f"Known: {', '.join(names())}, and ng:<Name> for nevergrad's"
        )
    return _REGISTRY[name], ()


def make(
    name: str,
    dim: int | None = None,
    *,
    lower: Any = None,
    upper: Any = None,
    budget: int,
    rng: RngLike = None,
    x0: Any = None,
    hierarchy: Sequence[Sequence[int]] | None = None,
    split: Sequence[float] | str | None = None,
    f0: float | None = None,
    keep: str | None = None,
    step_estimate: str | None = None,
    patience: int | None = None,
    **options: Any,
) -> Optimizer:
    """Build an optimizer by name.

    Args:
        name: a name of :func:`names`, or ``ng:<Name>``.
        dim, lower, upper: the box (``dim`` alone: ``[-1, 1]^dim``).
        budget: evaluations. rng: Generator, int seed or None. x0: start point (default centre).
        hierarchy: blocks of DOF indices: build the hierarchical H-X
            (:class:`~optimizers.hierarchical.Hierarchical`) with X = ``name`` in each block.
        split: ``"even"`` (default), ``"dof"``, ``"adaptive"`` or relative budget weights per
            block (only with ``hierarchy``).
        f0: the loss of ``x0`` if known (only with ``hierarchy``): the keep rule's first
            reference.
        keep, step_estimate, patience: the hierarchy's keep rule, step estimate and the
            patience of ``split="adaptive"`` (only with ``hierarchy``; see
            :mod:`optimizers.hierarchical`).
        **options: the algorithm's options (with ``hierarchy``: each step's); unknown ones are a
            ValueError naming those accepted. ``warm_start=`` with ``hierarchy`` is the
            wrapper's state (:meth:`Hierarchical.warm_state`).
    """
    factory, _ = _resolve(name)
    accepted = options_of(name)
    if accepted is not None:
        unknown = sorted(set(options) - set(accepted))
        if unknown:
            raise ValueError(
                f"{name!r} does not take option(s) {unknown}; it accepts: "
                f"{', '.join(accepted) or 'no options'}"
                + ("" if hierarchy is not None else " (and hierarchy=, split=)")
            )
    hier = {"keep": keep, "step_estimate": step_estimate, "patience": patience}
    hier = {k: v for k, v in hier.items() if v is not None}
    if hierarchy is not None:
        inner_options = dict(options)
        warm = inner_options.pop("warm_start", None)
        return Hierarchical(
            name,
            hierarchy,
            dim,
            split=split,
            inner_options=inner_options,
            f0=f0,
            lower=lower,
            upper=upper,
            budget=budget,
            rng=rng,
            x0=x0,
            warm_start=warm,
            **hier,
        )
    if split is not None or f0 is not None or hier:
        given = [k for k, v in (("split", split), ("f0", f0), *hier.items()) if v is not None]
        raise ValueError(f"{', '.join(given)}: these options only go with hierarchy=")
    common = {"lower": lower, "upper": upper, "budget": budget, "rng": rng, "x0": x0}
    if dim is not None:
        common["dim"] = dim
    if name.startswith("ng:"):
        return factory(name[3:], **common, **options)
    return factory(**common, **options)


def _register_builtins() -> None:
    from optimizers.apf import APF
    from optimizers.cmaes import CMAES
    from optimizers.de import DE, DERand1Bin
    from optimizers.psapf import PSAPF
    from optimizers.pso import PSO
    from optimizers.random_search import RandomSearch

    for cls in (APF, PSAPF, CMAES, DE, DERand1Bin, PSO, RandomSearch):
        register(cls)


class _RegistryFactory:
    """Picklable ``make(name, **options)`` for the inner optimizers of :class:`Hierarchical`."""

    def __init__(self, name: str, options: dict[str, Any]) -> None:
        self.name = name
        self.options = dict(options)

    def __call__(self, **kwargs: Any) -> Optimizer:
        return make(self.name, **kwargs, **self.options)


def _name_factory(name: str, options: dict[str, Any]) -> _RegistryFactory:
    _resolve(name)  # an unknown name is a ValueError now, not at the first step
    return _RegistryFactory(name, options)


_register_builtins()
hierarchical.set_name_factory(_name_factory)
