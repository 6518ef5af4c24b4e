"""The ``background`` masker: the object is what differs from a plain background.

For renders and studio shots: each frame's background colour is the median of its border (a
ring ``border`` x its short side wide), the object every pixel farther than ``tolerance`` from
it (Euclidean, in RGB levels), cleaned: small specks opened away, gaps closed, holes filled,
parts smaller than a tenth of the largest dropped. :func:`plain_background` tells whether a
frame has such a background at all (the ``auto`` masker asks it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.video import Video
from dmt_core.plugin.interfaces import BaseMasker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback
from dmt_plugins.maskers.common import filled_outlines, large_parts, masks_per_frame

#: Share of the border that must be within the tolerance of its median for a plain background.
PLAIN_SHARE = 0.9


@dataclass(frozen=True)
class BackgroundOptions:
    tolerance: float = option(
        30.0, "colour distance from the background that is object", minimum=1, maximum=255
    )
    border: float = option(
        0.04,
        "border ring whose median is the background colour, share of the short side",
        minimum=0.005,
        maximum=0.25,
    )


def border_pixels(frame: np.ndarray, border: float) -> np.ndarray:
    """(K, 3) float the pixels of the frame's border ring."""
    ring = max(1, round(border * min(frame.shape[:2])))
    parts = [frame[:ring], frame[-ring:], frame[:, :ring], frame[:, -ring:]]
    return np.concatenate([p.reshape(-1, 3) for p in parts]).astype(np.float64)


def background_colour(frame: np.ndarray, border: float) -> tuple[np.ndarray, float]:
    """The border's median colour and the share of the border within 25 levels of it."""
    pixels = border_pixels(frame, border)
    colour = np.median(pixels, axis=0)
    share = float((np.linalg.norm(pixels - colour, axis=1) < 25).mean())
    return colour, share


def plain_background(frame: np.ndarray, border: float = 0.04) -> bool:
    """True when the frame's border is one colour (a render, a studio backdrop)."""
    return background_colour(frame, border)[1] >= PLAIN_SHARE


class BackgroundMasker(BaseMasker):
    """Masks of what differs from each frame's plain background (see the module)."""

    name: ClassVar[str] = "background"
    summary: ClassVar[str] = "object masks from a plain background's colour (renders, studio)"
    Options: ClassVar[type] = BackgroundOptions

    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        return masks_per_frame(video, frames, progress, self.mask_of)

    def mask_of(self, frame: np.ndarray) -> np.ndarray:
        import cv2

        colour, _ = background_colour(frame, self.options.border)
        distance = np.linalg.norm(frame.astype(np.float64) - colour, axis=-1)
        mask = (distance > self.options.tolerance).astype(np.uint8)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
        return large_parts(filled_outlines(mask))
