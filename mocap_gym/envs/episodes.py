"""What both environments share: their sequences, and how a reset picks a frame and a start."""

from __future__ import annotations

from typing import Any

import numpy as np

from mocap_gym.datasets.sequence import Sequence
from mocap_gym.problem import Protocol, SequenceProblem, resolve_protocol, start_pose

RESET_OPTIONS = ("sequence", "frame", "start_pose")


def check_int(name: str, value: Any, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum``; a ValueError names ``name`` otherwise."""
    integral = isinstance(value, int | np.integer) or (
        isinstance(value, float) and np.isfinite(value) and value == int(value)
    )
    if isinstance(value, bool) or not integral:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    return int(value)


def problem_args(
    protocol: str | Protocol | None,
    rotation_radius: float | None,
    translation_radius: float | None,
    **kwargs: Any,
) -> tuple[Protocol, dict]:
    """The protocol, and the :class:`SequenceProblem` arguments it implies (radii given
    explicitly override the protocol's)."""
    p = resolve_protocol(protocol)
    radii = {}
    for key, value, default in (
        ("rotation_radius", rotation_radius, p.rotation_radius),
        ("translation_radius", translation_radius, p.translation_radius),
    ):
        if value is None:
            value = default
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
            raise ValueError(f"{key} must be a positive number, got {value!r}")
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{key} must be a positive finite number, got {value!r}")
        radii[key] = float(value)
    return p, dict(kwargs, fitness=p.fitness, geometry=p.geometry, **radii)


def expand_sequences(specs: Any) -> list[tuple[str, str, Sequence | str]]:
    """``[(reference, name, Sequence or source)]`` of an env's ``sequences``: a Sequence as
    itself; a string as a grid's sequence entry (a suite, ``"suite/sequence"``, a registered
    name, ``"package.module:function"`` or a sequence folder), expanded by the resolver the
    bench uses (:func:`mocap_gym.datasets.resolver.expand_sequence`; loaded when first used)."""
    from mocap_gym.datasets.resolver import expand_sequence, suite_index

    entries = list(specs) if isinstance(specs, list | tuple) else [specs]
    if not entries:
        raise ValueError("sequences must name at least one sequence")
    out: list[tuple[str, str, Sequence | str]] = []
    index = None
    for entry in entries:
        if isinstance(entry, Sequence):
            out.append((entry.name, entry.name, entry))
            continue
        if not isinstance(entry, str):
            raise ValueError(
                "a sequence must be a Sequence or a name a grid takes (a suite, 'suite/sequence', "
                f"a registered name, 'package.module:function' or a folder), got "
                f"{type(entry).__name__}"
            )
        index = suite_index() if index is None else index
        items, problem = expand_sequence(entry, index)
        if problem:
            raise ValueError(problem)
        out.extend(items)
    return out


class SequenceEpisodes:
    """Mixin: sequences (loaded lazily, one :class:`SequenceProblem` each) and the reset rule.

    The reset rule (``options`` of ``reset``): ``sequence`` (a name or index), ``frame``
    (default: the frame after the previous episode's when ``advance`` is true, else 0) and
    ``start_pose`` (default: the previous episode's estimate when its frame is the one before,
    the sequence's initial pose for frame 0, and the ground-truth pose of frame t−1 otherwise).
    """

    def _init_sequences(self, sequences: Any, problem_args: dict) -> None:
        self._seq_specs = expand_sequences(sequences)  # (reference, name, Sequence or source)
        self._problem_args = dict(problem_args)
        self._sequence_problems: dict[int, SequenceProblem] = {}
        self._seq_index = 0
        self._last: tuple[int, int, np.ndarray] | None = None  # (sequence, frame, estimate)

    def _sequence_problem(self, i: int) -> SequenceProblem:
        if i not in self._sequence_problems:
            ref, name, seq = self._seq_specs[i]
            if isinstance(seq, str):
                from mocap_gym.datasets.resolver import load_source

                seq = load_source(seq)
                self._seq_specs[i] = (ref, name, seq)
            self._sequence_problems[i] = SequenceProblem(seq, **self._problem_args)
        return self._sequence_problems[i]

    @property
    def sequence_problem(self) -> SequenceProblem:
        return self._sequence_problem(self._seq_index)

    def _seq_lookup(self, key: Any) -> int:
        if isinstance(key, int | np.integer):
            if not 0 <= int(key) < len(self._seq_specs):
                raise ValueError(f"sequence index {key} out of range 0..{len(self._seq_specs) - 1}")
            return int(key)
        for i, (ref, name, _) in enumerate(self._seq_specs):
            if key in (ref, name):
                return i
        names = [name for _, name, _ in self._seq_specs]
        raise ValueError(f"unknown sequence {key!r}; this env has {names}")

    def _choose_episode(self, options: dict | None, advance: bool = True) -> tuple[int, np.ndarray]:
        """Apply the reset rule: returns (frame, start pose (51,))."""
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict or None, got {options!r}")
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(
                f"unknown reset options {unknown}; expected {', '.join(RESET_OPTIONS)}"
            )
        if "sequence" in options:
            i = self._seq_lookup(options["sequence"])
            if i != self._seq_index:
                self._last = None
            self._seq_index = i
        seq = self.sequence_problem.sequence
        last = self._last if self._last and self._last[0] == self._seq_index else None
        if "frame" in options:
            frame = check_int("reset option 'frame'", options["frame"], 0)
        elif advance and last is not None and last[1] + 1 < len(seq):
            frame = last[1] + 1
        else:
            frame = 0
        if not 0 <= frame < len(seq):
            raise ValueError(f"frame {frame} out of range for {seq.name!r} ({len(seq)} frames)")
        if options.get("start_pose") is not None:
            raw = np.asarray(options["start_pose"])
            if raw.dtype.kind not in "iuf" or raw.shape != (51,) or not np.all(np.isfinite(raw)):
                raise ValueError(
                    "reset option 'start_pose' must be a finite (51,) real full pose, got "
                    f"dtype {raw.dtype} shape {raw.shape}"
                )
            start = raw.astype(np.float64)
        elif last is not None and last[1] == frame - 1:
            start = last[2]
        elif frame == 0 or seq.poses is not None:
            start = start_pose(seq, frame)
        else:
            raise ValueError(
                f"no start pose for frame {frame} of {seq.name!r}: pass options['start_pose']"
            )
        return frame, start
