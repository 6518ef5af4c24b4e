"""The ``none`` masker: every pixel belongs to the object."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.video import Video
from dmt_core.plugin.interfaces import BaseMasker
from dmt_core.progress import ProgressCallback, ProgressStage


class WholeFrameMasker(BaseMasker):
    """Masks covering the whole frame: for clips that show only the object on a plain ground."""

    name: ClassVar[str] = "none"
    summary: ClassVar[str] = "no object mask: the whole frame is the object"

    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        first, stop = frames.bounds(len(video), repr(str(video.path)))
        width, height = video.size
        with ProgressStage(progress, "masking", total=stop - first) as stage:
            stage.advance(stop - first)
        return np.ones((stop - first, height, width), dtype=bool)
