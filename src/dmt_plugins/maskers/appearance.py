"""The object's colours on a keyframe, and where a later frame shows them.

Propagation moves a mask by the motion of the corners inside it. Where the object is fast,
blurred or plain and its surroundings are textured (a dog among agility poles, a runner along a
wall, a duck on grass), those corners are the background's: the mask stays with the background,
frame after frame, and never comes back (docs/pipeline.md). What the chain still knows then is
what the object looked like on its keyframe. :class:`ColourModel` learns that once per chain,
the object's colours against its own surroundings'; :func:`relocated` moves a frame's mask,
within a short reach, to where those colours stand out best.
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
#: A mask moves only where the object's colours stand out by this much more than where it is
#: (in mean objectness, inside minus ring). Chosen leave-one-out over the fifteen dev clips
#: from 0.25, 0.5, 0.75 and 1 (docs/pipeline.md): smaller moves masks after noise, larger
#: leaves them on the background.
MARGIN = 0.5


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


def quantised(image: np.ndarray) -> np.ndarray:
    """(H, W) int: each pixel's colour bin, of LEVELS**3."""
    levels = image.astype(np.int32) * LEVELS // 256
    return (levels[..., 0] * LEVELS + levels[..., 1]) * LEVELS + levels[..., 2]


def ring_around(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels outside ``mask`` within :data:`RING` x its size of it."""
    import cv2

    width = max(2, round(RING * np.sqrt(mask.sum())))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * width + 1, 2 * width + 1))
    return (cv2.dilate(mask.astype(np.uint8), disc) > 0) & ~mask


def standout(objectness: np.ndarray, mask: np.ndarray) -> float:
    """Mean ``objectness`` (:meth:`ColourModel.objectness`) inside ``mask`` minus on the ring
    around it (:func:`ring_around`); -inf where the mask is empty."""
    if not mask.any():
        return -np.inf
    ring = ring_around(mask)
    return float(objectness[mask].mean() - (objectness[ring].mean() if ring.any() else 0.0))


def relocated(prior: np.ndarray, objectness: np.ndarray, reach: int) -> np.ndarray:
    """``prior`` (H, W) bool, not empty, shifted by at most ``reach`` px along each axis to where
    its inside looks most like the object and a ring around it least (``objectness`` (H, W)
    float32, see :meth:`ColourModel.objectness`); unshifted unless that stands out by
    ``MARGIN`` more than where the prior is. Comparing with the ring, not the inside alone,
    keeps a mask from moving after a change of light that darkens the object and its
    surroundings alike."""
    import cv2

    ring = ring_around(prior)
    outer = ring | prior
    ys, xs = np.nonzero(outer)
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    inside, around = prior[y0:y1, x0:x1], ring[y0:y1, x0:x1]
    template = (inside / inside.sum() - around / max(1, around.sum())).astype(np.float32)
    height, full_width = prior.shape
    wy0, wx0 = max(0, y0 - reach), max(0, x0 - reach)
    window = objectness[wy0 : min(height, y1 + reach), wx0 : min(full_width, x1 + reach)]
    score = cv2.matchTemplate(np.ascontiguousarray(window), template, cv2.TM_CCORR)
    best = np.unravel_index(np.argmax(score), score.shape)
    if score[best] <= score[y0 - wy0, x0 - wx0] + MARGIN:
        return prior
    shift = np.array([[1, 0, best[1] + wx0 - x0], [0, 1, best[0] + wy0 - y0]], np.float32)
    moved = cv2.warpAffine(prior.astype(np.uint8), shift, (full_width, height))
    return moved > 0
