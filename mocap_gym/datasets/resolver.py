"""One resolver from a sequence's name to the :class:`~mocap_gym.datasets.sequence.Sequence`.

A grid, a CLI or a script names a sequence in one of four ways:

* a suite, ``"builtin-small"``: all its sequences; ``"builtin-small@exact"``: at another mask
  noise level (:mod:`mocap_gym.datasets.synthetic.noise`);
* ``"suite/sequence"``, e.g. ``"builtin-small/S1_walking"``, ``"builtin-small@exact/S1_walking"``
  (:mod:`mocap_gym.datasets.suites`);
* a name given to :func:`register_sequence` in this process;
* ``"package.module:function"``: a callable that returns a Sequence;
* the path of a sequence folder (:doc:`docs/format.md`; it holds ``meta.json``), e.g. a custom
  recording of ``python -m mocap_gym.data generate --motion ...``. Its ref is the absolute
  path (the runs' identity: a folder rewritten in place keeps its results; give a new one a new
  path).

:func:`expand_sequence` turns one such entry into ``(ref, short name, source)`` triples, where
``source`` is a portable string that a worker process hands to :func:`load_source` to get the
Sequence itself: ``"suite:NAME"``, ``"py:module:qualname"``, ``"reg:NAME"`` or
``"dir:PATH"``. Factories that
are module-level functions travel to worker processes by their ``module:qualname``; a lambda or
a local function is only known to the process that registered it (``"reg:NAME"``).
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = [
    "expand_sequence",
    "load_source",
    "register_sequence",
    "registered_sequences",
    "suite_index",
    "unregister_sequence",
]

_SEQUENCES: dict[str, Callable[[], Any] | str] = {}


def register_sequence(name: str, factory: Callable[[], Any] | str) -> None:
    """Make ``name`` usable wherever a sequence is named: ``factory()`` returns a Sequence.

    ``factory`` is a callable or a ``"module:function"`` string. Module-level functions also
    work in worker processes (they are looked up there by ``module:qualname``); other callables
    work in this process only. A name clash with a different factory is a ValueError.
    """
    if not isinstance(name, str) or not name or "/" in name or ":" in name:
        raise ValueError(f"a sequence name is a non-empty string without '/' or ':', got {name!r}")
    if not (callable(factory) or (isinstance(factory, str) and ":" in factory)):
        raise ValueError(f"factory must be a callable or 'module:function', got {factory!r}")
    old = _SEQUENCES.get(name)
    if old is not None and old is not factory and old != factory:
        raise ValueError(
            f"sequence name {name!r} is already registered to {old!r}; "
            "unregister_sequence() it first or choose another name"
        )
    _SEQUENCES[name] = factory


def unregister_sequence(name: str) -> None:
    """Remove a name added by :func:`register_sequence` (no error if absent)."""
    _SEQUENCES.pop(name, None)


def registered_sequences() -> list[str]:
    """The names added by :func:`register_sequence`, sorted."""
    return sorted(_SEQUENCES)


def suite_index() -> dict[str, list[str]]:
    """Every suite → the short names of its sequences (``{"builtin-small": ["S1_walking", ...]}``)."""
    from mocap_gym.datasets import suites

    return {
        suite: [n.partition("/")[2] for n in suites.sequence_names(suite)]
        for suite in suites.suite_names()
    }


def _import_object(spec: str) -> Any:
    module, _, qual = spec.partition(":")
    if not module or not qual:
        raise ValueError(f"expected 'package.module:function', got {spec!r}")
    obj: Any = importlib.import_module(module)
    for part in qual.split("."):
        obj = getattr(obj, part)
    return obj


def _portable(factory: Callable[[], Any] | str, name: str) -> str:
    """How a worker process finds a registered factory: 'py:module:qualname' or 'reg:name'."""
    if isinstance(factory, str):
        return f"py:{factory}"
    module = getattr(factory, "__module__", None)
    qual = getattr(factory, "__qualname__", "")
    if module and module != "__main__" and "<" not in qual:
        return f"py:{module}:{qual}"
    return f"reg:{name}"


def expand_sequence(
    entry: str, index: dict[str, list[str]] | None = None
) -> tuple[list[tuple[str, str, str]], str | None]:
    """``entry`` → ([(ref, short name, source)], problem or None).

    ``index`` is :func:`suite_index` (computed when omitted; pass it when expanding many
    entries). A bad entry gives no triples and a one-line problem with close matches.
    """
    if index is None:
        index = suite_index()
    if not isinstance(entry, str) or not entry:
        return [], f"a sequence entry is a non-empty string, got {entry!r}"
    if entry in _SEQUENCES:
        return [(entry, entry, _portable(_SEQUENCES[entry], entry))], None
    folder = _sequence_folder(entry)
    if folder is not None:
        if not (folder / "meta.json").is_file():
            return [], (
                f"sequence folder {entry!r} has no meta.json: not a mocap_gym sequence "
                "(docs/format.md; make one with python -m mocap_gym.data generate --motion ...)"
            )
        ref = str(folder.resolve())
        return [(ref, folder.name, f"dir:{ref}")], None
    if ":" in entry:
        try:
            obj = _import_object(entry)
        except (ImportError, AttributeError, ValueError) as e:
            return [], f"sequence {entry!r}: cannot import it ({type(e).__name__}: {e})"
        if not callable(obj):
            return [], f"sequence {entry!r} is not a callable returning a Sequence"
        short = entry.rpartition(":")[2].rpartition(".")[2]
        return [(entry, short, f"py:{entry}")], None
    suite, sep, seq = entry.partition("/")
    base, at, noise = suite.partition("@")
    if at and base in index:  # a suite at another mask-noise level: SUITE@NOISE
        from mocap_gym.datasets.synthetic.noise import noise_names

        if noise not in noise_names():
            return [], (
                f"unknown mask noise level {noise!r} in {entry!r}; expected one of {noise_names()}"
            )
        index = {**index, suite: index[base]}
    if not sep and suite in index:
        return [(f"{entry}/{s}", s, f"suite:{entry}/{s}") for s in index[entry]], None
    if sep and suite in index:
        if seq in index[suite]:
            return [(entry, seq, f"suite:{entry}")], None
        close = difflib.get_close_matches(seq, index[suite], n=5, cutoff=0.5)
        return [], (
            f"sequence {seq!r} is not in suite {suite!r}; close matches: "
            f"{', '.join(close) or 'none'} (suite holds {', '.join(index[suite])})"
        )
    known = [*index, *(f"{s}/{q}" for s, qs in index.items() for q in qs), *_SEQUENCES]
    close = difflib.get_close_matches(entry, known, n=5, cutoff=0.5)
    return [], (
        f"unknown sequence {entry!r}; close matches: {', '.join(close) or 'none'}. Use a suite "
        f"({', '.join(index) or 'none known'}), 'suite/sequence', a name given to "
        "register_sequence(), 'package.module:function' or a sequence folder's path"
    )


def _sequence_folder(entry: str) -> Path | None:
    """``entry`` as a folder path when it names an existing folder (else None)."""
    path = Path(entry).expanduser()
    return (
        path if ("/" in entry or "\\" in entry or entry.startswith(".")) and path.is_dir() else None
    )


def load_source(source: str):
    """The Sequence a ``source`` string of :func:`expand_sequence` points to."""
    kind, _, rest = source.partition(":")
    if kind == "suite":
        from mocap_gym.datasets.suites import get_sequence

        return get_sequence(rest)
    if kind == "py":
        return _import_object(rest)()
    if kind == "dir":
        from mocap_gym.datasets.formats.disk_read import load_sequence

        return load_sequence(rest)
    if kind == "reg":
        if rest not in _SEQUENCES:
            raise ValueError(
                f"sequence {rest!r} was registered with a factory that is not importable "
                "(a lambda, a local or a __main__ function) and this worker process does not "
                "know it: use the serial executor, or register a module-level function"
            )
        factory = _SEQUENCES[rest]
        return _import_object(factory)() if isinstance(factory, str) else factory()
    raise ValueError(
        f"bad sequence source {source!r}; expected 'suite:NAME', 'py:module:function', "
        "'reg:NAME' or 'dir:PATH'"
    )
