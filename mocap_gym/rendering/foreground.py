"""One frame's foreground masks, prepared once for the rasterisers that count against them.

The fitness (:mod:`mocap_gym.fitness`) needs ``|F|`` per camera and the overlap ``|M ∧ F|`` of
every candidate's silhouette with it. A span rasteriser (the fast backend) sums the overlap of a
span ``[s, e)`` of row ``y`` as ``row_prefix[v, y, e] - row_prefix[v, y, s]`` (the skinned
geometry) or as the popcount of the span's bits AND the mask's bits ``row_bits`` (the parts),
never touching the mask; :class:`Foreground` computes ``|F|`` at once and the per-row prefix
sums and bits on first use, once per frame. It lives here, beside
the rasterisers, not in the fitness floor below them (docs/architecture.md).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

__all__ = ["Foreground"]


class Foreground:
    """One frame's foreground masks, with what every backend needs precomputed once.

    masks: (V, H, W) array, non-zero = foreground. ``area`` (V,) is ``|F_v|``; ``row_prefix``
    (V, H, W + 1) int32 holds per-row prefix sums (``row_prefix[v, y, x]`` = number of foreground
    pixels in row ``y`` left of column ``x``) and ``row_bits`` (V, H, ceil(W / 64)) uint64 the masks
    as bits, for span rasterisers, computed on first use.
    """

    def __init__(self, masks: np.ndarray) -> None:
        m = np.asarray(masks)
        if m.ndim != 3 or min(m.shape) == 0:
            raise ValueError(f"foreground masks must have shape (V, H, W), got {m.shape}")
        self.masks = np.ascontiguousarray(m != 0)
        self.masks.setflags(write=False)
        self.area = self.masks.reshape(len(m), -1).sum(1).astype(np.int64)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.masks.shape  # type: ignore[return-value]

    @cached_property
    def u8(self) -> np.ndarray:
        """The masks as contiguous uint8 0/1 (V, H, W)."""
        return self.masks.view(np.uint8)

    @cached_property
    def row_bits(self) -> np.ndarray:
        """The masks as bits (V, H, ceil(W / 64)) uint64: bit ``c`` of word ``w`` of row ``y`` is
        pixel ``(y, 64 w + c)``, for rasterisers that count ``|M ∧ F|`` word by word."""
        v, h, w = self.masks.shape
        nw = (w + 63) // 64
        padded = np.zeros((v, h, nw * 64), dtype=np.bool_)
        padded[:, :, :w] = self.masks
        packed = np.packbits(padded, axis=2, bitorder="little")  # 8 bytes a word
        out = np.ascontiguousarray(packed).view("<u8").astype(np.uint64)
        out.setflags(write=False)
        return out

    @cached_property
    def row_prefix(self) -> np.ndarray:
        v, h, w = self.masks.shape
        out = np.zeros((v, h, w + 1), dtype=np.int32)
        np.cumsum(self.masks, axis=2, dtype=np.int32, out=out[:, :, 1:])
        return out
