"""The ``overlay`` exporter: the source video with the sketch drawn over it, as an MP4.

This is how a result is judged at a glance and shared. The sketch is placed in the video's own
pixel frame (:func:`dmt_core.data.placement.in_video_frame`) and drawn in one ink colour over
the frames it was made from, the video washed towards white by ``fade`` so the strokes read.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from dmt_core.data.animation import SketchAnimation
from dmt_core.data.placement import canvas_record, in_video_frame
from dmt_core.errors import InputError
from dmt_core.plugin.interfaces import BaseExporter
from dmt_core.plugin.options import option
from dmt_plugins.exporters.frame_based import Sampled, draw_frame, sample
from dmt_plugins.exporters.raster import write_mp4
from dmt_plugins.exporters.style import parse_colour

if TYPE_CHECKING:
    from dmt_core.data.video import Video


@dataclass(frozen=True)
class OverlayOptions:
    colour: str = option("#0050ff", "ink colour of the strokes, #RRGGBB")
    fade: float = option(
        0.35, "how far the video is washed towards white (0: as shot)", minimum=0, maximum=1
    )
    video: str = option("", "the source video (default: the one the animation records)")


class OverlayExporter(BaseExporter):
    """The source video, frame by frame, with the sketch over it (MP4, the video's size)."""

    name: ClassVar[str] = "overlay"
    summary: ClassVar[str] = "the source video with the sketch drawn over it (MP4)"
    suffix: ClassVar[str] = ".mp4"
    stem: ClassVar[str] = "sketch-overlay"  # beside the mp4 exporter's sketch.mp4
    Options: ClassVar[type] = OverlayOptions

    def validate(self) -> None:
        parse_colour(self.options.colour)
        if self.options.video and not Path(self.options.video).exists():
            raise InputError(f"overlay video {self.options.video!r} does not exist")

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        from dmt_core.data.video import Video

        placed = in_video_frame(animation)
        record = canvas_record(placed)
        source = self.options.video or dict(animation.metadata).get("source") or ""
        if not source or not Path(source).exists():
            raise InputError(
                f"the overlay needs the source video, and {source!r} is not there; give it "
                "with -O exporter.overlay.video=PATH"
            )
        video = Video.open(source)
        if list(video.size) != list(record["video_size"]):
            raise InputError(
                f"{source!r} is {video.size[0]} x {video.size[1]} but the animation was made "
                f"from a {record['video_size'][0]} x {record['video_size'][1]} video"
            )
        indices = np.asarray(record["video_indices"], int)
        if indices.max() >= len(video):
            raise InputError(
                f"the animation shows frame {indices.max()} of its video; {source!r} has "
                f"{len(video)} frames"
            )
        sampled = sample(placed, fps)
        nearest = np.rint(placed.source_positions(sampled.times)).astype(int) % len(indices)
        write_mp4(path, self._frames(sampled, video, indices[nearest]), fps, placed.canvas_size)

    def _frames(self, sampled: Sampled, video: Video, under: np.ndarray) -> Iterator[np.ndarray]:
        """Each output frame: the video frame ``under`` it (the nearest source frame in time),
        faded, the ink over it."""
        ink = np.asarray(parse_colour(self.options.colour), np.float64)
        for k, index in enumerate(under):
            frame = video.frame(int(index)).astype(np.float64)
            paper = frame + self.options.fade * (255.0 - frame)
            grey = draw_frame(sampled.points[k], sampled.widths[k], video.size)
            cover = (1.0 - grey.astype(np.float64) / 255.0)[..., None]
            yield np.rint(paper * (1.0 - cover) + ink * cover).astype(np.uint8)
