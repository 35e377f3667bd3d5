"""Headless OpenGL for pyrender: platform choice, compatibility patches, one context per process.

Everything that touches OpenGL in mocap_gym goes through this module, because three things must
happen *before* anything imports ``OpenGL`` or ``pyrender`` and only once per process:

1. **Platform.** PyOpenGL binds to one platform when ``OpenGL.platform`` is first imported, read
   from ``PYOPENGL_PLATFORM``. :func:`select_platform` honours a value the user set (``egl`` or
   ``osmesa``); otherwise it picks ``egl`` when ``libEGL`` loads (GPU drivers, or Mesa's
   llvmpipe on a CPU: Debian ``libegl1 libegl-mesa0 libgl1-mesa-dri``), else ``osmesa`` when
   ``libOSMesa`` loads *and* PyOpenGL is at least 3.1.4 (Debian ``libosmesa6``), else it raises
   :class:`GLUnavailableError` saying which packages to install.
2. **numpy 2.** pyrender 0.1.45 uses ``np.infty`` (removed in numpy 2.0) in ``Mesh.bounds``; the
   alias is restored as ``np.inf`` (the same object numpy 1 had).
3. **OSMesa shader-cache leak.** pyrender's ``ShaderProgramCache.get_program`` keys its cache on
   ``OpenGL.contextdata.getContext()``. With PyOpenGL >= 3.1.4 on OSMesa that returns a fresh
   ctypes pointer object per call, so the cache never hits: every render compiles ~32 programs
   (3x slower, about 2.3 GB leaked per 400 renders). :func:`_patch_shader_cache` replaces the
   method at import (never by editing site-packages) with the same code keyed on the pointer's
   integer value. It is harmless on EGL, whose context handle is already stable.

:func:`shared_offscreen` hands out the single pyrender ``OffscreenRenderer`` of the process
(created lazily, resized on demand, deleted when its last user releases it): two pyrender EGL
contexts, or a pyrender and a moderngl context, in one process crash each other.

The pins behind all this are documented in ``docs/rendering.md``.
"""

from __future__ import annotations

import atexit
import ctypes
import ctypes.util
import os
import sys
import threading
from importlib import metadata
from types import ModuleType
from typing import Any

import numpy as np

__all__ = [
    "DEBIAN_PACKAGES",
    "GLUnavailableError",
    "gl_platform",
    "import_pyrender",
    "release_offscreen",
    "select_platform",
    "shared_offscreen",
]

#: Platforms pyrender can render offscreen with.
PLATFORMS = ("egl", "osmesa")
#: Debian packages each platform needs (CPU rendering through Mesa; a GPU driver brings its own EGL).
DEBIAN_PACKAGES: dict[str, tuple[str, ...]] = {
    "egl": ("libegl1", "libegl-mesa0", "libgl1-mesa-dri"),
    "osmesa": ("libosmesa6",),
}
#: Oldest PyOpenGL whose OSMesa platform works with pyrender (pyrender itself pins 3.1.0).
OSMESA_MIN_PYOPENGL = (3, 1, 4)


class GLUnavailableError(RuntimeError):
    """No headless OpenGL platform can be used in this process (says what to install)."""


_lock = threading.RLock()
_platform: str | None = None


def _version_tuple(text: str) -> tuple[int, ...]:
    out = []
    for part in text.split("."):
        digits = "".join(ch for ch in part if ch.isdigit())
        if not digits:
            break
        out.append(int(digits))
    return tuple(out)


def _pyopengl_version() -> tuple[int, ...] | None:
    try:
        return _version_tuple(metadata.version("PyOpenGL"))
    except metadata.PackageNotFoundError:
        return None


def _loads(*names: str) -> bool:
    """Whether a shared library (``EGL`` → libEGL.so.1 and so on) can be loaded."""
    for name in names:
        path = ctypes.util.find_library(name)
        for candidate in (path, f"lib{name}.so.1", f"lib{name}.so"):
            if not candidate:
                continue
            try:
                ctypes.CDLL(candidate)
            except OSError:
                continue
            return True
    return False


def _install_hint(reason: str) -> str:
    egl = " ".join(DEBIAN_PACKAGES["egl"])
    osm = " ".join(DEBIAN_PACKAGES["osmesa"])
    return (
        f"{reason}. mocap_gym renders with pyrender through headless OpenGL: install EGL "
        f"(Debian/Ubuntu: `apt-get install {egl}`; a GPU driver ships its own libEGL), or OSMesa "
        f"(`apt-get install {osm}` plus `pip install 'PyOpenGL>=3.1.4'`, which pip will flag "
        f"against pyrender's PyOpenGL==3.1.0 pin; see docs/rendering.md). Choose one with "
        f"PYOPENGL_PLATFORM=egl or PYOPENGL_PLATFORM=osmesa."
    )


def select_platform() -> str:
    """Choose and export ``PYOPENGL_PLATFORM`` (``"egl"`` or ``"osmesa"``); idempotent.

    Must run before anything imports ``OpenGL.platform``. Raises :class:`GLUnavailableError`
    (what to install) when no platform can work, and ``ValueError`` for an unsupported value of
    ``PYOPENGL_PLATFORM`` or when OpenGL was already imported with another platform.
    """
    global _platform
    with _lock:
        if _platform is not None:
            return _platform
        requested = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
        if requested and requested not in PLATFORMS:
            raise ValueError(
                f"PYOPENGL_PLATFORM must be one of {PLATFORMS} for offscreen pyrender, got "
                f"{os.environ['PYOPENGL_PLATFORM']!r}; unset it to choose automatically"
            )
        if "OpenGL.platform" in sys.modules and not requested:
            raise ValueError(
                "OpenGL was imported before mocap_gym.rendering.gl chose a platform, so PyOpenGL "
                "bound to its default (an X11/GLX display), which cannot render headless; set "
                "PYOPENGL_PLATFORM=egl (or osmesa) in the environment, or import "
                "mocap_gym.rendering.gl first"
            )
        pyopengl = _pyopengl_version()
        if pyopengl is None:
            raise GLUnavailableError(
                "PyOpenGL is not installed: `pip install 'mocap-gym[render]'` (pyrender pins "
                "PyOpenGL==3.1.0)"
            )
        osmesa_ok = pyopengl >= OSMESA_MIN_PYOPENGL
        if requested == "egl":
            if not _loads("EGL"):
                raise GLUnavailableError(
                    _install_hint("PYOPENGL_PLATFORM=egl but libEGL does not load")
                )
            chosen = "egl"
        elif requested == "osmesa":
            if not _loads("OSMesa"):
                raise GLUnavailableError(
                    _install_hint("PYOPENGL_PLATFORM=osmesa but libOSMesa does not load")
                )
            if not osmesa_ok:
                raise GLUnavailableError(
                    _install_hint(
                        f"PYOPENGL_PLATFORM=osmesa needs PyOpenGL >= 3.1.4, found "
                        f"{'.'.join(map(str, pyopengl))}"
                    )
                )
            chosen = "osmesa"
        elif _loads("EGL"):
            chosen = "egl"
        elif osmesa_ok and _loads("OSMesa"):
            chosen = "osmesa"
        else:
            why = "libEGL does not load" + (
                ""
                if osmesa_ok
                else f" and PyOpenGL {'.'.join(map(str, pyopengl))} < 3.1.4 rules out OSMesa"
            )
            if osmesa_ok:
                why += " and neither does libOSMesa"
            raise GLUnavailableError(_install_hint(why))
        os.environ["PYOPENGL_PLATFORM"] = chosen
        _platform = chosen
        return chosen


def gl_platform() -> str | None:
    """The platform chosen by :func:`select_platform`, or ``None`` before it ran."""
    return _platform


def _restore_numpy_aliases() -> None:
    """pyrender 0.1.45 uses ``np.infty``, removed in numpy 2.0: restore it as ``np.inf``."""
    if not hasattr(np, "infty"):
        setattr(np, "infty", np.inf)  # noqa: B010 (ruff NPY201 would rewrite np.infty)


def _context_key(context: Any) -> Any:
    """A hashable, stable key for a GL context handle: the raw pointer value when it has one."""
    if isinstance(context, int):
        return context
    value = getattr(context, "value", None)  # c_void_p and friends
    if isinstance(value, int):
        return value
    try:
        return ctypes.cast(context, ctypes.c_void_p).value
    except (TypeError, ctypes.ArgumentError):
        return context  # already a plain hashable object (not a ctypes pointer)


def _patch_shader_cache(pyrender_shader_program: ModuleType) -> None:
    """Key pyrender's shader cache on the context pointer's value (see the module docstring).

    The replacement is pyrender 0.1.45's ``ShaderProgramCache.get_program`` with one change,
    the ``cid`` line. Applied once; marked with ``_mocap_gym_patched``.
    """
    cache_cls = pyrender_shader_program.ShaderProgramCache
    if getattr(cache_cls.get_program, "_mocap_gym_patched", False):
        return
    ShaderProgram = pyrender_shader_program.ShaderProgram
    import OpenGL.contextdata

    def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
        if defines is None:
            defines = {}
        filenames = [x for x in (vertex_shader, fragment_shader, geometry_shader) if x is not None]
        names = [os.path.split(fn)[1] for fn in filenames]
        cid = _context_key(OpenGL.contextdata.getContext())  # the fix: the pointer's value
        key = (cid, *sorted([(s, 1) for s in names] + [(d, defines[d]) for d in defines]))
        if key not in self._program_cache:
            paths = [os.path.join(self.shader_dir, fn) for fn in filenames]
            if len(paths) == 2:
                paths.append(None)
            vs, fs, gs = paths
            self._program_cache[key] = ShaderProgram(
                vertex_shader=vs, fragment_shader=fs, geometry_shader=gs, defines=defines
            )
        return self._program_cache[key]

    get_program._mocap_gym_patched = True  # type: ignore[attr-defined]
    get_program.__doc__ = cache_cls.get_program.__doc__
    cache_cls.get_program = get_program


_pyrender: ModuleType | None = None


def import_pyrender() -> ModuleType:
    """``import pyrender`` with the platform chosen and the patches applied; returns the module."""
    global _pyrender
    with _lock:
        if _pyrender is not None:
            return _pyrender
        select_platform()
        _restore_numpy_aliases()
        try:
            import pyrender
            import pyrender.shader_program
        except ImportError as exc:
            raise GLUnavailableError(
                f"cannot import pyrender ({exc}); install the extra: pip install 'mocap-gym[render]'"
            ) from exc
        _patch_shader_cache(pyrender.shader_program)
        _pyrender = pyrender
        return pyrender


class _Shared:
    """The process's one OffscreenRenderer, reference-counted by its users."""

    def __init__(self) -> None:
        self.renderer: Any = None
        self.users: set[int] = set()
        self.pid: int | None = None


_shared = _Shared()
_orphans: list[Any] = []  # contexts inherited through fork: never touched, never collected


@atexit.register
def _delete_at_exit() -> None:
    # Delete the context while the interpreter is intact (pyrender's __del__ at teardown is not).
    with _lock:
        if _shared.renderer is not None and _shared.pid == os.getpid():
            _shared.renderer.delete()
        _shared.renderer, _shared.users, _shared.pid = None, set(), None


def shared_offscreen(owner: object, width: int, height: int) -> Any:
    """The process's pyrender ``OffscreenRenderer``, sized ``width x height``, registered to ``owner``.

    Creates the GL context on first use. Callers must hold :data:`render_lock` around renders
    (pyrender makes the context current in ``render``) and call :func:`release_offscreen` when
    done. Raises :class:`GLUnavailableError` when the context cannot be created.
    """
    pyrender = import_pyrender()
    with _lock:
        if _shared.renderer is not None and _shared.pid != os.getpid():
            # A forked child inherits a context it must not use (nor delete): start afresh.
            _orphans.append(_shared.renderer)
            _shared.renderer, _shared.users, _shared.pid = None, set(), None
        if _shared.renderer is None:
            try:
                _shared.renderer = pyrender.OffscreenRenderer(int(width), int(height))
            except Exception as exc:
                raise GLUnavailableError(
                    _install_hint(
                        f"creating a pyrender {_platform} context failed "
                        f"({type(exc).__name__}: {exc})"
                    )
                ) from exc
            _shared.pid = os.getpid()
        _shared.users.add(id(owner))
        r = _shared.renderer
        r.viewport_width, r.viewport_height = int(width), int(height)
        return r


def release_offscreen(owner: object) -> None:
    """Unregister ``owner``; the GL context is deleted when its last user goes."""
    with _lock:
        _shared.users.discard(id(owner))
        if not _shared.users and _shared.renderer is not None:
            if _shared.pid == os.getpid():
                _shared.renderer.delete()
            _shared.renderer, _shared.pid = None, None


#: Hold around every render through the shared renderer (it is not thread-safe).
render_lock = _lock


class SharedContextUser:
    """Mixin for the users of the shared offscreen context (the pyrender backend, the scene
    renderer of the recordings): an idempotent :meth:`close`, a context manager, and a close at
    garbage collection. Subclasses set ``self._gl`` (from :func:`shared_offscreen`) and
    ``self._closed = False`` once they hold the context."""

    _gl: Any = None
    _closed: bool = True

    def close(self) -> None:
        """Release the shared GL context (deleted with its last user); idempotent."""
        if not self._closed:
            self._closed = True
            if self._gl is not None:
                release_offscreen(self)
                self._gl = None

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            if not getattr(self, "_closed", True):
                self.close()
        except Exception:  # nothing to report to at interpreter teardown
            pass
