"""Where a later frame shows the object's colours: a mask moved to them.

Propagation moves a mask by the motion of the corners inside it. Where the object is fast,
blurred or plain and its surroundings are textured (a dog among agility poles, a runner along a
wall, a duck on grass), those corners are the background's: the mask stays with the background,
frame after frame, and never comes back (docs/pipeline.md). What the chain still knows then is
what the object looked like on its keyframe (:class:`~dmt_core.pipeline.appearance.ColourModel`,
learned once per chain); :func:`relocated` moves a frame's mask, within a reach, to where those
colours stand out best.
"""

from __future__ import annotations

import numpy as np

from dmt_core.pipeline.appearance import ring_around

#: A mask moves only where the object's colours stand out by this much more than where it is
#: (in mean objectness, inside minus ring). Chosen leave-one-out over the fifteen dev clips
#: from 0.25, 0.5, 0.75 and 1 (docs/pipeline.md): smaller moves masks after noise, larger
#: leaves them on the background.
MARGIN = 0.5


def relocated(prior: np.ndarray, objectness: np.ndarray, reach: int) -> np.ndarray:
    """``prior`` (H, W) bool, not empty, shifted by at most ``reach`` px along each axis to where
    its inside looks most like the object and the ring around it (:func:`ring_around`) least
    (``objectness`` (H, W) float32, see :meth:`ColourModel.objectness`); unshifted unless that
    stands out by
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
