"""Moved to :mod:`mocap_gym.problem` (the problem layer); these names keep working.

``Tracking`` is now :class:`mocap_gym.problem.SequenceProblem`.
"""

from mocap_gym.problem.frame import (
    BudgetExhausted,
    FrameProblem,
    SequenceProblem,
    resolve_model_body,
)

Tracking = SequenceProblem

__all__ = ["BudgetExhausted", "FrameProblem", "SequenceProblem", "Tracking", "resolve_model_body"]
