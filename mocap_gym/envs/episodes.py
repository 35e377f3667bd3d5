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


def resolve_sequence(seq: str | Sequence) -> Sequence:
    """A :class:`Sequence` from itself or from a suite name such as ``"builtin-small/S1_walking"``."""
    if isinstance(seq, Sequence):
        return seq
    if isinstance(seq, str):
        from mocap_gym.datasets.suites import get_sequence

        return get_sequence(seq)
    raise ValueError(f"a sequence must be a Sequence or a suite name, got {type(seq).__name__}")


class SequenceEpisodes:
    """Mixin: sequences (loaded lazily, one :class:`SequenceProblem` each) and the reset rule.

    The reset rule (``options`` of ``reset``): ``sequence`` (a name or index), ``frame``
    (default: the frame after the previous episode's when ``advance`` is true, else 0) and
    ``start_pose`` (default: the previous episode's estimate when its frame is the one before,
    the sequence's initial pose for frame 0, and the ground-truth pose of frame t−1 otherwise).
    """

    def _init_sequences(self, sequences: Any, tracking_args: dict) -> None:
        seqs = list(sequences) if isinstance(sequences, list | tuple) else [sequences]
        if not seqs:
            raise ValueError("sequences must name at least one sequence")
        self._seq_specs = seqs
        self._tracking_args = dict(tracking_args)
        self._trackings: dict[int, SequenceProblem] = {}
        self._seq_index = 0
        self._last: tuple[int, int, np.ndarray] | None = None  # (sequence, frame, estimate)

    def _tracking(self, i: int) -> SequenceProblem:
        if i not in self._trackings:
            self._seq_specs[i] = resolve_sequence(self._seq_specs[i])
            self._trackings[i] = SequenceProblem(self._seq_specs[i], **self._tracking_args)
        return self._trackings[i]

    @property
    def tracking(self) -> SequenceProblem:
        return self._tracking(self._seq_index)

    def _seq_lookup(self, key: Any) -> int:
        if isinstance(key, int | np.integer):
            if not 0 <= int(key) < len(self._seq_specs):
                raise ValueError(f"sequence index {key} out of range 0..{len(self._seq_specs) - 1}")
            return int(key)
        names = [s.name if isinstance(s, Sequence) else s for s in self._seq_specs]
        if key not in names:
            raise ValueError(f"unknown sequence {key!r}; this env has {names}")
        return names.index(key)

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
        seq = self.tracking.sequence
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
