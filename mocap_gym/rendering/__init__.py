"""Silhouette renderers behind one interface (:class:`~mocap_gym.rendering.base.SilhouetteRenderer`).

Backends, by name (:func:`backends`, :func:`make_renderer`):

* ``"fast"`` (default): :class:`mocap_gym.rendering.fast.FastRenderer`, numba scan-line spans;
  CPU, single-threaded. Geometries ``"parts"`` (the rigid tracking model's 16 hulls, the
  default) and ``"skinned"`` (the decimated skinned mesh, closer to the full one: docs/rendering.md).
* ``"pyrender"``: :class:`mocap_gym.rendering.pyrender_backend.PyrenderRenderer`, OpenGL via
  pyrender, the correctness reference and visualiser. Imported lazily, so this package imports
  without pyrender installed.
"""

from __future__ import annotations

import importlib
from typing import Any

from mocap_gym.rendering.base import SilhouetteRenderer
from mocap_gym.rendering.foreground import Foreground

#: Backend name -> "module:Class", imported on first use.
_BACKENDS: dict[str, str] = {
    "fast": "mocap_gym.rendering.fast:FastRenderer",
    "pyrender": "mocap_gym.rendering.pyrender_backend:PyrenderRenderer",
}
DEFAULT_BACKEND = "fast"


def backends() -> tuple[str, ...]:
    """Names of the registered backends (whether or not their dependencies are installed)."""
    return tuple(_BACKENDS)


def backend_class(backend: str) -> type[SilhouetteRenderer]:
    """The renderer class of ``backend``; ValueError if unknown, ImportError if not installed."""
    if backend not in _BACKENDS:
        raise ValueError(f"unknown rendering backend {backend!r}; available: {list(_BACKENDS)}")
    module, cls = _BACKENDS[backend].split(":")
    return getattr(importlib.import_module(module), cls)


def make_renderer(
    backend: str, rig, body, geometry: str = "parts", **kw: Any
) -> SilhouetteRenderer:
    """Build the renderer ``backend`` for a camera rig and a body; ``kw`` go to its constructor.

    ``geometry``: ``"parts"`` or ``"skinned"`` (both backends); an unknown one is a ValueError
    listing the backend's ``GEOMETRIES``.
    """
    return backend_class(backend)(rig, body, geometry, **kw)


__all__ = [
    "DEFAULT_BACKEND",
    "Foreground",
    "SilhouetteRenderer",
    "backend_class",
    "backends",
    "make_renderer",
]
