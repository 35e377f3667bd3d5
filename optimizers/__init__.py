"""optimizers: a generic ask/tell optimizer zoo (independent of mocap_gym).

``make(name, dim=D, budget=B, rng=seed, **options)`` builds one (``names()`` lists them; add
``hierarchy=blocks`` for the hierarchical variant). The ask/tell contract and the
:class:`Optimizer` base class are in :mod:`optimizers.optimizer`, population-based algorithms
build on :mod:`optimizers.generational`; warm starts and knobs are in :mod:`optimizers.warm`,
the hierarchy in :mod:`optimizers.hierarchical`, the registry in :mod:`optimizers.registry`.
"""

from optimizers.blocks import apportion, as_blocks
from optimizers.generational import GenerationalOptimizer
from optimizers.hierarchical import Hierarchical
from optimizers.optimizer import BudgetExhaustedError, Optimizer, Result, minimize
from optimizers.registry import make, names, options_of, register
from optimizers.space import BOUNDARIES
from optimizers.warm import Knob, WarmState

__all__ = [
    "BOUNDARIES",
    "BudgetExhaustedError",
    "GenerationalOptimizer",
    "Hierarchical",
    "Knob",
    "Optimizer",
    "Result",
    "WarmState",
    "apportion",
    "as_blocks",
    "make",
    "minimize",
    "names",
    "options_of",
    "register",
]
