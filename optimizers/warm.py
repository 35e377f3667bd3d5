"""Warm starts: the state an optimizer hands over to the next problem, and knobs a controller sets.

A :class:`WarmState` is what :meth:`Optimizer.warm_state` returns: a frozen, picklable record of
the algorithm's name, the dimension ``D`` and a payload of numpy arrays and floats (the particles,
the mean and covariance, the population, ...; each algorithm documents its payload). The next
problem's optimizer is built from it with ``make(name, ..., warm_start=state)`` (or the class's
``warm_start=`` keyword): same box shape, a fresh budget, the given ``rng``. Same seed and same
state give the same run.

Positions in the payload are absolute coordinates of the box. :meth:`WarmState.recentred` expresses
them relative to a new centre (new coordinates = old coordinates − offset), for a problem whose
box moved with its centre (the tracker's frame-relative box around the previous estimate).

A :class:`Knob` declares one attribute a controller may change while a run goes on (for example
CMA-ES's σ); each optimizer class lists its knobs in the class attribute ``knobs``.
"""

from __future__ import annotations

import dataclasses
import pickle
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["Knob", "WarmState"]


@dataclasses.dataclass(frozen=True)
class Knob:
    """One setting a controller may change during a run.

    Attributes:
        attr: the optimizer's attribute that holds it (read and written by ``get_knob`` /
            ``set_knob``).
        low, high: the admissible range, in the attribute's own units.
        scale: ``"linear"`` or ``"log"``: how a controller should map an action onto the range.
        doc: what it does, with its unit.
    """

    attr: str
    low: float
    high: float
    scale: str = "linear"
    doc: str = ""

    def __post_init__(self) -> None:
        if self.scale not in ("linear", "log"):
            raise ValueError(f"Knob scale must be 'linear' or 'log', got {self.scale!r}")
        if not (np.isfinite(self.low) and np.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"Knob needs finite low < high, got {self.low}, {self.high}")
        if self.scale == "log" and self.low <= 0:
            raise ValueError(f"a log-scale Knob needs low > 0, got {self.low}")


def _frozen_value(key: str, v: Any) -> Any:
    if isinstance(v, WarmState) or v is None or isinstance(v, str):
        return v
    if isinstance(v, tuple):
        return tuple(_frozen_value(key, e) for e in v)
    if isinstance(v, bool):
        raise ValueError(f"WarmState payload {key!r} must be numbers or arrays, got a bool")
    if isinstance(v, int | float | np.integer | np.floating):
        return float(v) if isinstance(v, float | np.floating) else int(v)
    a = np.array(v)
    if a.dtype.kind not in "iuf":
        raise ValueError(
            f"WarmState payload {key!r} must be numbers or numeric arrays, got dtype {a.dtype}"
        )
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True, eq=False)
class WarmState:
    """The state an optimizer hands over to the next problem (see the module docstring).

    Attributes:
        algorithm: the registry name of the algorithm that wrote it (``"cmaes"``, ...).
        dim: the dimension ``D`` of its box.
        payload: name → read-only numpy array, float, int, string, or tuple of those (the
            hierarchical wrapper keeps one inner :class:`WarmState` or ``None`` per step).
        positions: the payload keys whose last axis is a point of the box (shifted by
            :meth:`recentred`); everything else (velocities, σ, covariances) is unchanged.
    """

    algorithm: str
    dim: int
    payload: Mapping[str, Any]
    positions: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.algorithm, str) or not self.algorithm:
            raise ValueError(f"WarmState.algorithm must be a name, got {self.algorithm!r}")
        if isinstance(self.dim, bool) or not isinstance(self.dim, int | np.integer) or self.dim < 1:
            raise ValueError(f"WarmState.dim must be an int >= 1, got {self.dim!r}")
        if not isinstance(self.payload, Mapping):
            raise ValueError(f"WarmState.payload must be a mapping, got {type(self.payload)}")
        payload = {str(k): _frozen_value(str(k), v) for k, v in self.payload.items()}
        object.__setattr__(self, "dim", int(self.dim))
        object.__setattr__(self, "payload", payload)
        object.__setattr__(self, "positions", tuple(self.positions))
        for k in self.positions:
            a = payload.get(k)
            if not isinstance(a, np.ndarray) or a.ndim < 1 or a.shape[-1] != self.dim:
                raise ValueError(
                    f"WarmState position {k!r} must be an array whose last axis has {self.dim} "
                    f"entries, got {getattr(a, 'shape', a)!r}"
                )

    # --------------------------------------------------------------------- transformations
    def recentred(self, offset: Any) -> WarmState:
        """A copy with every position expressed relative to a new centre.

        Args:
            offset: ``(D,)`` the new centre in the old coordinates (box units): new coordinates
                = old coordinates − ``offset``.
        """
        off = np.asarray(offset)
        if off.dtype.kind not in "iuf" or off.shape != (self.dim,) or not np.all(np.isfinite(off)):
            raise ValueError(f"offset must be a finite ({self.dim},) array, got {offset!r}")
        off = off.astype(np.float64)
        payload = dict(self.payload)
        for k in self.positions:
            payload[k] = payload[k] - off
        steps = payload.get("steps")
        if isinstance(steps, tuple) and "blocks" in payload:
            payload["steps"] = tuple(
                None if s is None else s.recentred(off[np.asarray(b)])
                for s, b in zip(steps, payload["blocks"], strict=True)
            )
        return WarmState(self.algorithm, self.dim, payload, self.positions)

    # --------------------------------------------------------------------- (de)serialisation
    def to_bytes(self) -> bytes:
        """A pickle of this state (what :meth:`from_bytes` and ``warm_start=`` read back)."""
        return pickle.dumps(self)

    @classmethod
    def from_bytes(cls, data: bytes) -> WarmState:
        """Unpickle a state written by :meth:`to_bytes`; ValueError for anything else.

        Only unpickle data you trust: unpickling runs code chosen by whoever wrote it.
        """
        try:
            state = pickle.loads(data)
        except Exception as err:
            raise ValueError(f"not a pickled WarmState (corrupt data: {err})") from None
        if not isinstance(state, cls):
            raise ValueError(f"expected a pickled WarmState, got a pickled {type(state).__name__}")
        return state

    # --------------------------------------------------------------------- checks for readers
    def array(self, key: str, shape: tuple[int | None, ...]) -> np.ndarray:
        """The payload array ``key`` as float64, checked finite and of ``shape`` (``None``: any).

        Raises:
            ValueError: missing, of another shape or not finite (a corrupt payload).
        """
        if key not in self.payload:
            raise ValueError(
                f"corrupt WarmState for {self.algorithm!r}: payload has no {key!r} "
                f"(has {sorted(self.payload)})"
            )
        a = np.asarray(self.payload[key])
        ok = a.dtype.kind in "iuf" and a.ndim == len(shape)
        ok = ok and all(s is None or s == n for s, n in zip(shape, a.shape, strict=False))
        if not ok:
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise ValueError(
                f"corrupt WarmState for {self.algorithm!r}: {key!r} must have shape {want}, "
                f"got {a.shape} (dtype {a.dtype})"
            )
        a = a.astype(np.float64)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"corrupt WarmState for {self.algorithm!r}: {key!r} is not finite")
        return a

    def __repr__(self) -> str:
        keys = ", ".join(sorted(self.payload))
        return f"WarmState(algorithm={self.algorithm!r}, dim={self.dim}, payload: {keys})"
