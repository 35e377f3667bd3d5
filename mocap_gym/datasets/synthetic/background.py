"""Foreground masks by background subtraction against a per-pixel colour model of the empty scene.

The paper (§3.2) segments the subject against a per-pixel colour model learnt from images of the
empty scene (HumanEva ships a background video per camera). This module implements it with
shadow suppression after

    T. Horprasert, D. Harwood, L. S. Davis, "A statistical approach for real-time robust
    background subtraction and shadow detection", ICCV FRAME-RATE Workshop, 1999.

Model (:meth:`BackgroundModel.fit`, K frames of the empty scene, (K, H, W, C) uint8): per pixel
and channel the mean ``E`` and standard deviation ``s`` (floored at ``min_std`` grey levels, so
a perfectly static synthetic scene does not give zero variances). For an image ``I``:

* brightness distortion ``alpha = sum(I E / s²) / sum(E² / s²)`` (the scale of ``E`` closest to
  ``I``; 1 = as bright as the background, < 1 darker);
* chromaticity distortion ``CD = || (I - alpha E) / s ||`` (colour change orthogonal to
  brightness).

Both are normalised per pixel by their RMS over the training frames (``a`` and ``b``, floored at
``min_alpha_rms`` / ``min_cd_rms``), giving ``alpha_n = (alpha - 1) / a`` and ``cd_n = CD / b``.
A pixel is **foreground** when ``cd_n > tau_cd`` (its colour changed) or ``alpha_n < tau_dark``
(far darker than any shadow) or ``alpha_n > tau_bright`` (far brighter than a highlight); else it
is background, a **shadow** (``alpha_n < tau_shadow``) or a highlight, and shadows and highlights
are not foreground. For grey cameras (C = 1, or three equal channels) ``CD`` is always 0 and only
the brightness tests apply, so a dark subject on a bright floor is still found but a shadow as dark
as the subject is not suppressed: grey cameras have no chromaticity to tell them apart.

``method="mahalanobis"`` is the plain per-pixel colour model without shadow suppression: a pixel
is foreground when ``sum(((I - E) / s)²) > tau_mahal²`` (diagonal covariance).

Post-processing (both methods): morphological opening (``open_size``, removes speckle), closing
(``close_size``, fills pinholes) and removal of connected components smaller than ``min_area``
pixels. Defaults (table):

=================  =======  ========================================================
parameter          default  meaning
=================  =======  ========================================================
``min_std``        2.0      floor of the per-pixel channel std, grey levels
``tau_cd``         5.0      chromaticity distortion threshold (in RMS units)
``tau_dark``       -25.0    below: darker than a shadow can be -> foreground
``tau_bright``     10.0     above: brighter than a highlight -> foreground
``tau_shadow``     -3.0     below (but above ``tau_dark``): shadow, not foreground
``tau_mahal``      4.0      Mahalanobis distance threshold (method "mahalanobis")
``min_alpha_rms``  0.02     floor of ``a`` (2 % brightness change is 1 RMS unit)
``min_cd_rms``     0.5      floor of ``b``
``open_size``      3        opening kernel (pixels; 0 or 1 = none)
``close_size``     5        closing kernel (pixels; 0 or 1 = none)
``min_area``       20       smallest kept connected component (pixels; 0 = keep all)
=================  =======  ========================================================

The thresholds are ours (Horprasert et al. pick theirs from a detection rate on their data);
with the floors above they find a subject whose colour differs from the background by about 20
grey levels in one channel at a noise of 2 grey levels, and suppress a shadow that keeps at least
half the background's brightness (``alpha >= 0.5`` where the brightness RMS is at its 2 % floor).
A darker shadow, or a subject of the background's colour but darker, can be confused: that is the
method's known limit, not a bug.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["BackgroundModel"]


@dataclass
class BackgroundModel:
    """Per-pixel colour model of the empty scene; see the module docstring for the method."""

    method: str = "horprasert"
    min_std: float = 2.0
    tau_cd: float = 5.0
    tau_dark: float = -25.0
    tau_bright: float = 10.0
    tau_shadow: float = -3.0
    tau_mahal: float = 4.0
    min_alpha_rms: float = 0.02
    min_cd_rms: float = 0.5
    open_size: int = 3
    close_size: int = 5
    min_area: int = 20

    def __post_init__(self) -> None:
        if self.method not in ("horprasert", "mahalanobis"):
            raise ValueError(f"method must be 'horprasert' or 'mahalanobis', got {self.method!r}")
        if not self.tau_dark < self.tau_shadow <= 0 < self.tau_bright:
            raise ValueError(
                "thresholds must satisfy tau_dark < tau_shadow <= 0 < tau_bright, got "
                f"{self.tau_dark}, {self.tau_shadow}, {self.tau_bright}"
            )
        self.mean: np.ndarray | None = None

    # ------------------------------------------------------------------ fitting
    @staticmethod
    def _as_frames(frames: np.ndarray, what: str) -> np.ndarray:
        a = np.asarray(frames)
        want = 3 if what == "image" else 4
        if a.ndim == want - 1:  # grey images without a channel axis
            a = a[..., None]
        if a.ndim != want or a.dtype != np.uint8:
            shape = "(H, W, C)" if what == "image" else "(K, H, W, C)"
            raise ValueError(f"{what} must be uint8 {shape}, got {a.dtype} {a.shape}")
        return a

    def fit(self, frames: np.ndarray) -> BackgroundModel:
        """Learn the model from K frames of the empty scene, (K, H, W, C) or (K, H, W) uint8.

        K >= 2 is needed for a variance; returns ``self``.
        """
        f = self._as_frames(frames, "frames")
        if f.shape[0] < 2:
            raise ValueError(f"fit needs at least 2 background frames, got {f.shape[0]}")
        x = f.astype(np.float32)
        self.mean = x.mean(axis=0)  # (H, W, C)
        self.std = np.maximum(x.std(axis=0), np.float32(self.min_std))
        self.inv_var = 1.0 / self.std**2
        self._den = np.maximum((self.mean**2 * self.inv_var).sum(-1), 1e-6)  # (H, W)
        alpha, cd = self._distortions(x)
        self.alpha_rms = np.maximum(
            np.sqrt(np.mean((alpha - 1.0) ** 2, axis=0)), np.float32(self.min_alpha_rms)
        )
        self.cd_rms = np.maximum(np.sqrt(np.mean(cd**2, axis=0)), np.float32(self.min_cd_rms))
        return self

    def _distortions(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """alpha, CD of images x (..., H, W, C) float32."""
        assert self.mean is not None
        alpha = (x * self.mean * self.inv_var).sum(-1) / self._den
        resid = (x - alpha[..., None] * self.mean) / self.std
        return alpha, np.sqrt((resid**2).sum(-1))

    # ------------------------------------------------------------------ classification
    def _check_image(self, image: np.ndarray) -> np.ndarray:
        if self.mean is None:
            raise ValueError("BackgroundModel.fit(frames) must be called before foreground()")
        img = self._as_frames(image, "image")
        if img.shape != self.mean.shape:
            raise ValueError(
                f"image must be {self.mean.shape} like the background frames, got {img.shape}"
            )
        return img.astype(np.float32)

    def classify(self, image: np.ndarray) -> np.ndarray:
        """(H, W) uint8 labels before morphology: 0 background, 1 foreground, 2 shadow, 3 highlight."""
        x = self._check_image(image)
        if self.method == "mahalanobis":
            d2 = (((x - self.mean) / self.std) ** 2).sum(-1)
            return (d2 > self.tau_mahal**2).astype(np.uint8)
        alpha, cd = self._distortions(x)
        a_n = (alpha - 1.0) / self.alpha_rms
        cd_n = cd / self.cd_rms
        fg = (cd_n > self.tau_cd) | (a_n < self.tau_dark) | (a_n > self.tau_bright)
        labels = np.zeros(a_n.shape, np.uint8)
        labels[(a_n < self.tau_shadow) & ~fg] = 2
        labels[(a_n > -self.tau_shadow) & ~fg] = 3
        labels[fg] = 1
        return labels

    def foreground(self, image: np.ndarray) -> np.ndarray:
        """(H, W) bool foreground mask of ``image`` (H, W, C) or (H, W) uint8, after morphology."""
        m = (self.classify(image) == 1).astype(np.uint8)
        if self.open_size > 1:
            k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (self.open_size,) * 2)
            m = cv2.morphologyEx(m, cv2.MORPH_OPEN, k)
        if self.close_size > 1:
            k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (self.close_size,) * 2)
            m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k)
        if self.min_area > 0 and m.any():
            n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
            keep = np.zeros(n, bool)
            keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= self.min_area
            m = keep[lab].astype(np.uint8)
        return m.astype(bool)
