"""optimizers: a generic ask/tell optimizer zoo (independent of mocap_gym).

``make(name, dim=D, budget=B, rng=seed, **options)`` builds one (``names()`` lists them; add
``hierarchy=blocks`` for the hierarchical variant); the protocol is in :mod:`optimizers.base`.
"""

from optimizers.base import (
    BudgetExhaustedError,
    GenerationalOptimizer,
    Optimizer,
    Result,
    minimize,
)
from optimizers.hierarchical import Hierarchical
from optimizers.registry import make, names, options_of, register

__all__ = [
    "BudgetExhaustedError",
    "GenerationalOptimizer",
    "Hierarchical",
    "Optimizer",
    "Result",
    "make",
    "minimize",
    "names",
    "options_of",
    "register",
]
