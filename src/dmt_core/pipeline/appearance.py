"""The object's colours on a frame whose mask is right, and how much a mask's inside shows them.

Masks fail on fast, blurred or plain objects before textured surroundings: the corners a
propagation follows are the background's, and the mask stays with the background. What is
still known then is what the object looked like on a frame whose mask is right (a keyframe, the
frame a user selected on). :class:`ColourModel` learns the object's colours against its own
surroundings' there; propagation (``dmt_plugins.maskers.propagate``) moves masks to where they
stand out, and the mask checks (:mod:`dmt_core.pipeline.mask_checks`) flag the frames whose
masks no longer show them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Levels per RGB channel of the colour histograms (16**3 bins).
LEVELS = 16
#: The object's surroundings on its keyframe: pixels outside its mask but within this share of
#: its size (the square root of its area). Local, because what the mask must not slide onto is
#: what lies next to the object, not the far side of the frame.
SURROUNDINGS = 1.0
#: Objectness is a log-likelihood ratio, clipped to +-this so that one colour seen only on the
#: object (or only off it) cannot outweigh the rest of the mask.
LIMIT = 3.0
#: The ring around a mask whose colours the mask's are compared with, a share of its size.
RING = 0.15


@dataclass(frozen=True)
class ColourModel:
    """The object's colours against its surroundings' on one frame.

    ``table``: (LEVELS**3,) float32, per quantised RGB colour, log P(colour | object) /
    P(colour | surroundings), Laplace-smoothed and clipped to [-LIMIT, LIMIT].
    """

    table: np.ndarray

    @classmethod
    def learn(cls, image: np.ndarray, mask: np.ndarray) -> ColourModel:
        """From ``image`` (H, W, 3) uint8 RGB and the object's ``mask`` (H, W) bool, not empty."""
        import cv2

        reach = max(3, round(SURROUNDINGS * np.sqrt(mask.sum())))
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * reach + 1, 2 * reach + 1))
        surroundings = (cv2.dilate(mask.astype(np.uint8), disc) > 0) & ~mask
        colours = quantised(image)
        bins = LEVELS**3
        on = np.bincount(colours[mask], minlength=bins) + 1.0
        off = np.bincount(colours[surroundings], minlength=bins) + 1.0
        ratio = np.log((on / on.sum()) / (off / off.sum()))
        return cls(np.clip(ratio, -LIMIT, LIMIT).astype(np.float32))

    def objectness(self, image: np.ndarray) -> np.ndarray:
        """(H, W) float32: how much each pixel of ``image`` (H, W, 3) uint8 RGB looks like the
        object rather than its surroundings (positive: the object)."""
        return self.table[quantised(image)]


def ring_around(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels outside ``mask`` within :data:`RING` x its size of it."""
    import cv2

    width = max(2, round(RING * np.sqrt(mask.sum())))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * width + 1, 2 * width + 1))
    return (cv2.dilate(mask.astype(np.uint8), disc) > 0) & ~mask


def quantised(image: np.ndarray) -> np.ndarray:
    """(H, W) int: each pixel's colour bin, of LEVELS**3."""
    levels = image.astype(np.int32) * LEVELS // 256
    return (levels[..., 0] * LEVELS + levels[..., 1]) * LEVELS + levels[..., 2]
