"""A default saliency map for the initial stroke density, when the encoder offers none."""

from __future__ import annotations

import numpy as np


def spectral_residual(image: np.ndarray) -> np.ndarray:
    """(H, W) saliency in [0, 1] of an RGB uint8 image: OpenCV's spectral residual
    (opencv-contrib's ``cv2.saliency``), smoothed and rescaled."""
    import cv2

    # The contrib module's saliency is missing from OpenCV's stubs.
    detector = cv2.saliency.StaticSaliencySpectralResidual_create()  # type: ignore[attr-defined]
    ok, result = detector.computeSaliency(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        return np.full(image.shape[:2], 0.5, np.float32)
    result = cv2.GaussianBlur(result.astype(np.float32), (0, 0), 3)
    low, high = float(result.min()), float(result.max())
    return ((result - low) / (high - low + 1e-12)).astype(np.float32)
