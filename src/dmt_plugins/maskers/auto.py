"""The ``auto`` masker, the default: it looks at the clip and picks a masker, and says which.

A clip whose first frame has a plain background (its border one colour: a render, a studio
shot) gets ``background``; any other gets ``tracks`` (the region that moves). The choice is said
as a note (``logging``, logger ``dmt.maskers``: one line on stderr, and in run.json).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.video import Video
from dmt_core.plugin.interfaces import BaseMasker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback
from dmt_plugins.maskers.background import BackgroundMasker, plain_background
from dmt_plugins.maskers.motion import MotionMasker, MotionMaskerOptions

LOG = logging.getLogger("dmt.maskers")


@dataclass(frozen=True)
class AutoOptions:
    tracker: str = option(
        MotionMaskerOptions.tracker, "tracker of the moving-region masker, when it is chosen"
    )


class AutoMasker(BaseMasker):
    """Chooses ``background`` or ``tracks`` from the clip (see the module)."""

    name: ClassVar[str] = "auto"
    summary: ClassVar[str] = "chooses: background colour on a plain ground, else moving region"
    Options: ClassVar[type] = AutoOptions

    def choose(self, video: Video, frames: FrameRange = WHOLE) -> BaseMasker:
        """The masker for this clip, and a note saying which and why."""
        first, _ = frames.bounds(len(video), repr(str(video.path)))
        if plain_background(video.frame(first)):
            LOG.info("masker 'auto' chose 'background': the frame's border is one plain colour")
            return BackgroundMasker()
        LOG.info(
            "masker 'auto' chose 'tracks' (the region that moves): the background is not plain"
        )
        return MotionMasker(MotionMasker.Options(tracker=self.options.tracker))

    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        return self.choose(video, frames).masks(video, frames, progress=progress)
