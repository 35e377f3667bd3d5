"""mocap_gym: Gymnasium environments and benchmarks for markerless human motion capture.

Units throughout: millimetres and radians. World frame: Z up, the body's rest pose faces -Y,
its left side is +X (see :mod:`mocap_gym.body.skeleton`).
"""

__version__ = "0.1.0"

from mocap_gym.envs import register_envs as _register_envs

_register_envs()
