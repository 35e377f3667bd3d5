"""optimizers: a generic ask/tell optimizer zoo (independent of mocap_gym).

``make(name, dim=D, budget=B, rng=seed, **options)`` builds one (``names()`` lists them; add
``hierarchy=blocks`` for the hierarchical variant); the protocol is in :mod:`optimizers.base`,
warm starts and knobs in :mod:`optimizers.warm`, the hierarchy in :mod:`optimizers.hierarchical`.
"""

from optimizers.base import (
    BOUNDARIES,
    BudgetExhaustedError,
    GenerationalOptimizer,
    Optimizer,
    Result,
    minimize,
)
from optimizers.blocks import apportion, as_blocks
from optimizers.hierarchical import Hierarchical
from optimizers.registry import make, names, options_of, register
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
