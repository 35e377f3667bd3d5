"""mocap_gym: Gymnasium environments and benchmarks for markerless human motion capture.

Units throughout: millimetres and radians. World frame: Z up, the body's rest pose faces -Y,
its left side is +X (see :mod:`mocap_gym.body.skeleton`).

The stable names (imported lazily, so ``import mocap_gym`` stays light): :func:`track`,
:func:`get_sequence`, :func:`load_sequence`, :func:`hold_baseline`, :func:`optimum_baseline`,
:class:`Protocol`, :func:`get_protocol`, :data:`PROTOCOLS`, :class:`SequenceProblem`,
:class:`FrameProblem`, and the env ids
``mocap_gym/Frame-v0`` and ``mocap_gym/Control-v0`` (registered on import).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

from mocap_gym.envs import ENV_IDS
from mocap_gym.envs import register_envs as _register_envs

_register_envs()

#: stable name -> the module that defines it
_LAZY = {
    "track": "mocap_gym.tracking.tracker",
    "TrackResult": "mocap_gym.tracking.tracker",
    "hold_baseline": "mocap_gym.tracking.tracker",
    "optimum_baseline": "mocap_gym.tracking.optimum",
    "get_sequence": "mocap_gym.datasets.suites",
    "load_sequence": "mocap_gym.datasets.formats.disk",
    "Protocol": "mocap_gym.problem",
    "PROTOCOLS": "mocap_gym.problem",
    "get_protocol": "mocap_gym.problem",
    "SequenceProblem": "mocap_gym.problem",
    "FrameProblem": "mocap_gym.problem",
}

__all__ = ["ENV_IDS", "__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'mocap_gym' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
