"""Mask noise as a dial: how the foreground masks of a synthetic recording are made.

A level fixes the camera sensor (:class:`~mocap_gym.datasets.synthetic.recording.SensorModel`)
and the segmentation (:class:`~mocap_gym.datasets.synthetic.background.BackgroundModel`, or the
exact silhouettes). Suites take a level in their name, ``SUITE@LEVEL/SEQUENCE`` (e.g.
``builtin-small@exact/S1_walking``; :mod:`mocap_gym.datasets.suites`).

============  ====================================================================================
level         masks
============  ====================================================================================
``exact``     the subject's exact visible silhouettes (what a perfect segmentation gives: the
              pixels of the subject that the scene does not hide)
``lab``       background subtraction as a lab tunes it (the default of the current suites): the
              Horprasert model with its chromaticity threshold at 2.5 RMS units (``tau_cd``),
              low enough that clothes close to the scene's colour are still found; its errors
              are balanced, as a real lab's are: missed pixels where the subject matches the
              scene, and extra ones from shadow remnants at the feet and blurred boundaries
``bgsub-v1``  the first suites' background subtraction (``tau_cd`` = 5): few false pixels but
              many holes, the masks of ``builtin-v1``
``harsh``     a poor capture: 1.4 times the sensor noise and twice the flicker, ``tau_cd`` = 4
              and a 5-pixel opening; the masks lose thin limbs and large parts of the body
============  ====================================================================================

Each level's IoU, precision and recall on the built-in suites: ``docs/format.md`` (Suites,
versions and mask noise). Per sequence: ``python -m mocap_gym.data info SUITE``
(:func:`sequence_mask_quality`).
"""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mocap_gym.datasets.synthetic.background import BackgroundModel
from mocap_gym.datasets.synthetic.recording import SensorModel, load_ideal_masks, mask_quality

__all__ = ["NOISE_LEVELS", "MaskNoise", "get_noise", "noise_names", "sequence_mask_quality"]


@dataclass(frozen=True)
class MaskNoise:
    """A mask-noise level: sensor + segmentation (``ideal``: the exact silhouettes instead)."""

    name: str
    ideal: bool = False
    sensor: SensorModel = field(default_factory=SensorModel)
    #: Overrides of :class:`BackgroundModel`'s defaults, as (field, value) pairs.
    background: tuple[tuple[str, Any], ...] = ()

    def background_model(self) -> BackgroundModel:
        """The (unfitted) segmentation of this level."""
        return BackgroundModel(**dict(self.background))

    def params(self) -> dict:
        """Everything that shapes this level's masks (JSON-ready; part of the suites' cache keys)."""
        bg = self.background_model()
        return {
            "name": self.name,
            "ideal": self.ideal,
            "sensor": dataclasses.asdict(self.sensor),
            "background_model": None if self.ideal else dataclasses.asdict(bg),
        }


NOISE_LEVELS: dict[str, MaskNoise] = {
    "exact": MaskNoise("exact", ideal=True),
    "lab": MaskNoise("lab", background=(("tau_cd", 2.5),)),
    "bgsub-v1": MaskNoise("bgsub-v1"),
    "harsh": MaskNoise(
        "harsh",
        sensor=SensorModel(noise_std=3.5, flicker_std=0.016),
        background=(("tau_cd", 4.0), ("open_size", 5)),
    ),
}


def noise_names() -> list[str]:
    """The mask-noise levels, from the cleanest to the noisiest."""
    return list(NOISE_LEVELS)


def get_noise(name: str) -> MaskNoise:
    """The level ``name``; ValueError listing the valid levels otherwise."""
    if not isinstance(name, str) or name not in NOISE_LEVELS:
        close = difflib.get_close_matches(str(name), noise_names(), n=2, cutoff=0.5)
        hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
        raise ValueError(
            f"unknown mask noise level {name!r}; expected one of {noise_names()}{hint}"
        )
    return NOISE_LEVELS[name]


def sequence_mask_quality(sequence: Any, frames: range | None = None) -> dict[str, float]:
    """Mask quality of a recorded sequence against its exact silhouettes (``ideal_masks/``).

    Per frame, the masks of all cameras are pooled: ``iou = |M ∧ I| / |M ∨ I|``,
    ``precision = |M ∧ I| / |M|``, ``recall = |M ∧ I| / |I|`` over the frame's pixels.
    Returns ``{"iou_mean", "iou_min", "precision_mean", "precision_min", "recall_mean",
    "recall_min", "frames"}``: the mean over frames and the worst frame. ValueError if the
    sequence has no exact silhouettes (a recording made without ``store_ideal``).
    """
    from mocap_gym.datasets.formats.disk import DiskSequence

    if not isinstance(sequence, DiskSequence) or not (sequence.path / "ideal_masks").is_dir():
        raise ValueError(
            f"sequence {getattr(sequence, 'name', sequence)!r} has no exact silhouettes to "
            "compare its masks with (only synthetic recordings keep them, in ideal_masks/)"
        )
    idx = range(len(sequence)) if frames is None else frames
    if len(idx) == 0:
        raise ValueError("sequence_mask_quality needs at least one frame")
    per = {"iou": [], "precision": [], "recall": []}
    for t in idx:
        masks = np.asarray(sequence.masks(t), bool)
        ideal = load_ideal_masks(sequence, t)
        q = mask_quality(
            masks.reshape(1, -1, masks.shape[-1]), ideal.reshape(1, -1, ideal.shape[-1])
        )
        for k in per:
            per[k].append(float(q[k][0]))
    out: dict[str, float] = {}
    for k, v in per.items():
        out[f"{k}_mean"] = round(float(np.mean(v)), 4)
        out[f"{k}_min"] = round(float(np.min(v)), 4)
    out["frames"] = len(idx)
    return out
