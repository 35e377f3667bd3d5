"""The per-frame problem layer: between the data (sequences, renderers, fitness) and its users
(the tracker, both environments, the bench).

* :mod:`~mocap_gym.problem.protocol`: :class:`Protocol`, every per-frame choice as data, and the
  named protocols (``paper``, ``mmocap``, ``fair``, ``aided``).
* :mod:`~mocap_gym.problem.frame`: :class:`SequenceProblem` (a sequence with its renderer, body,
  layout and fitness) and :class:`FrameProblem` (one frame: normalised box, budgeted fitness,
  eq.-20 error).
* :mod:`~mocap_gym.problem.algorithm`: what a zoo name means (``"h-"`` names, PSAPF's
  partitions).
* :mod:`~mocap_gym.problem.frame_start`: the frames a run tracks, each frame's seed, the first
  start pose.
* :mod:`~mocap_gym.problem.solver`: :class:`FrameSolver`, which builds each frame's optimizer as
  the protocol says, runs it, and picks the estimate.
"""

from mocap_gym.problem.algorithm import AlgorithmSpec, Hierarchy, parse_algorithm
from mocap_gym.problem.frame import (
    FrameProblem,
    SequenceProblem,
    resolve_model_body,
)
from mocap_gym.problem.frame_start import frame_indices, frame_rng, start_pose
from mocap_gym.problem.protocol import (
    DEFAULT_PROTOCOL,
    FAMILIES,
    PROTOCOLS,
    Protocol,
    SearchRules,
    family_of,
    get_protocol,
    load_protocol,
    protocol_names,
    resolve_protocol,
)
from mocap_gym.problem.solver import (
    FrameOutcome,
    FrameSolver,
    elitist_estimate,
    sequence_problem,
    validate_algorithm,
)

__all__ = [
    "DEFAULT_PROTOCOL",
    "FAMILIES",
    "PROTOCOLS",
    "AlgorithmSpec",
    "FrameOutcome",
    "FrameProblem",
    "FrameSolver",
    "Hierarchy",
    "Protocol",
    "SearchRules",
    "SequenceProblem",
    "elitist_estimate",
    "family_of",
    "frame_indices",
    "frame_rng",
    "get_protocol",
    "load_protocol",
    "parse_algorithm",
    "protocol_names",
    "resolve_model_body",
    "resolve_protocol",
    "sequence_problem",
    "start_pose",
    "validate_algorithm",
]
