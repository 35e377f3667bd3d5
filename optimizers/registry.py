"""The registry of the zoo: ``make(name, ...)``, ``names()``, ``register(name, cls)``.

Built-in names: ``apf``, ``psapf``, ``cmaes``, ``de``, ``de-rand-1-bin``, ``pso``, ``random``;
``ng:<Name>`` for any nevergrad optimizer (see :mod:`optimizers.nevergrad_adapter`); third-party
optimizers are found through the entry-point group ``mocap_gym.optimizers`` (entry-point name =
registry name, value = an :class:`~optimizers.base.Optimizer` subclass or a factory taking the
same keywords), or registered at run time with :func:`register`.

Hierarchical variants (H-X) are not separate names: pass ``hierarchy=blocks`` (and optionally
``split=weights``) to :func:`make`, e.g. ``make("cmaes", dim=39, budget=500,
hierarchy=[[0, 1, 2, 3, 4, 5], [6, 7, 8], ...])``; every name works both ways.
"""

from __future__ import annotations

import difflib
import inspect
from collections.abc import Callable, Sequence
from importlib.metadata import entry_points
from typing import Any

from optimizers.base import Optimizer, RngLike

__all__ = ["ENTRY_POINT_GROUP", "make", "names", "options_of", "register"]

ENTRY_POINT_GROUP = "mocap_gym.optimizers"
_COMMON = ("dim", "lower", "upper", "budget", "rng", "x0")
_REGISTRY: dict[str, Callable[..., Optimizer]] = {}
_ENTRY_POINTS_LOADED = False


def register(name: str, cls: Callable[..., Optimizer]) -> None:
    """Register an optimizer class (or factory) under ``name``; a name clash is a ValueError.

    ``cls`` is called as ``cls(lower=..., upper=..., budget=..., rng=..., x0=..., **options)``.
    """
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
    """Sorted registry names; ``nevergrad=True`` adds every ``ng:<Name>``."""
    _load_entry_points()
    out = sorted(_REGISTRY)
    if nevergrad:
        from optimizers.nevergrad_adapter import nevergrad_names

        out += [f"ng:{n}" for n in nevergrad_names()]
    return out


def options_of(name: str) -> list[str] | None:
    """Accepted option names of ``name`` (``None``: any keyword is accepted)."""
    factory, extra = _resolve(name)
    target = factory.__init__ if inspect.isclass(factory) else factory
    accepted = list(extra)
    for p in inspect.signature(target).parameters.values():
        if p.kind is inspect.Parameter.VAR_KEYWORD:
            if not inspect.isclass(factory) or not issubclass(factory, Optimizer):
                return None
            continue
        keyword = p.kind in (
            inspect.Parameter.KEYWORD_ONLY,
            inspect.Parameter.POSITIONAL_OR_KEYWORD,
        )
        if keyword and p.name not in (*_COMMON, "self", "optimizer"):
            accepted.append(p.name)
    return sorted(set(accepted))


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
    split: Sequence[float] | None = None,
    f0: float | None = None,
    **options: Any,
) -> Optimizer:
    """Build an optimizer by name.

    Args:
        name: a name of :func:`names`, or ``ng:<Name>``.
        dim, lower, upper: the box (``dim`` alone: ``[-1, 1]^dim``).
        budget: evaluations. rng: Generator, int seed or None. x0: start point (default centre).
        hierarchy: blocks of DOF indices: build the hierarchical H-X
            (:class:`~optimizers.hierarchical.Hierarchical`) with X = ``name`` in each block.
        split: relative budget per block (only with ``hierarchy``; default even).
        f0: the loss of ``x0`` if known (only with ``hierarchy``): a first step that would
            worsen it is not kept either.
        **options: the algorithm's options; unknown ones are a ValueError naming those accepted.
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
    if hierarchy is not None:
        from optimizers.hierarchical import Hierarchical

        return Hierarchical(
            name,
            hierarchy,
            dim,
            split=split,
            inner_options=options,
            f0=f0,
            lower=lower,
            upper=upper,
            budget=budget,
            rng=rng,
            x0=x0,
        )
    if split is not None or f0 is not None:
        raise ValueError("split= and f0= only go with hierarchy=")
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
        register(cls.name, cls)


_register_builtins()
