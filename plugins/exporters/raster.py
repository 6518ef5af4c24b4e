"""Raster exporters: ``gif``, ``mp4`` and ``png`` (a folder of frames), drawn independently of
the differentiable rasterizer (:mod:`dmt_plugins.exporters.frames`)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np

from dmt_core.animation import SketchAnimation
from dmt_core.atomic import atomic_path
from dmt_core.errors import DmtError
from dmt_core.interfaces import BaseExporter
from dmt_core.options import option
from dmt_plugins.exporters.frames import draw_frames, sample
from dmt_plugins.exporters.reveal import RevealOptions, reveal_of

GIF_MAX_FPS = 50.0  # browsers clamp shorter GIF delays (10 ms) to 100 ms


def gif_durations_cs(frames: int, fps: float) -> list[int]:
    """Per-frame delays in centiseconds whose running sum tracks k * 100 / fps, so the rounding
    error is carried forward instead of piling up (24 fps: 4, 4, 5, 4, 4, 4, ...)."""
    ends = np.floor(np.arange(1, frames + 1) * 100.0 / fps + 0.5).astype(int)
    return np.diff(np.concatenate([[0], ends])).clip(min=1).tolist()


@dataclass(frozen=True)
class RasterOptions(RevealOptions):
    """What every raster export takes (a draw-on reveal)."""


def raster_frames(animation: SketchAnimation, fps: float, options: RasterOptions):
    """The (H, W) uint8 grey frames of ``animation`` at ``fps``, drawn as ``options`` say."""
    sampled = sample(animation, fps)
    reveal = reveal_of(sampled.points, fps, options)
    return draw_frames(sampled, animation.canvas_size, reveal)


@dataclass(frozen=True)
class GifOptions(RasterOptions):
    palette: Literal["bilevel", "grey4", "grey16"] = option(
        "bilevel", "colours: black and white (smallest), or 4 / 16 grey levels (anti-aliased)"
    )


class GifExporter(BaseExporter):
    """An animated GIF, looping forever; frame rates above 50 are resampled to 50."""

    name: ClassVar[str] = "gif"
    summary: ClassVar[str] = "animated GIF, looping, exact frame timing, compact palette"
    suffix: ClassVar[str] = ".gif"
    Options: ClassVar[type] = GifOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        from PIL import Image

        rate = min(float(fps), GIF_MAX_FPS)
        levels = {"bilevel": 2, "grey4": 4, "grey16": 16}[self.options.palette]
        images = []
        for grey in raster_frames(animation, rate, self.options):
            if levels == 2:
                images.append(
                    Image.fromarray(grey).point(lambda v: 255 if v >= 128 else 0).convert("1")
                )
            else:
                step = 255 / (levels - 1)
                quantised = (np.round(grey / step) * step).astype(np.uint8)
                images.append(
                    Image.fromarray(quantised).convert(
                        "P", palette=Image.Palette.ADAPTIVE, colors=levels
                    )
                )
        with atomic_path(path, keep_suffix=True) as temp:
            images[0].save(
                temp,
                save_all=True,
                append_images=images[1:],
                loop=0,
                duration=[10 * d for d in gif_durations_cs(len(images), rate)],
                disposal=1,
            )


class PngFramesExporter(BaseExporter):
    """A folder of PNG frames, ``frame_00000.png`` ..., grey, anti-aliased."""

    name: ClassVar[str] = "png"
    summary: ClassVar[str] = "a folder of anti-aliased PNG frames"
    suffix: ClassVar[str] = ""
    stem: ClassVar[str] = "sketch-png"
    Options: ClassVar[type] = RasterOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        from PIL import Image

        with atomic_path(path, directory=True) as folder:
            for k, grey in enumerate(raster_frames(animation, fps, self.options)):
                Image.fromarray(grey).save(Path(folder) / f"frame_{k:05d}.png", optimize=True)


class Mp4Exporter(BaseExporter):
    """An MP4 video (OpenCV, mp4v codec)."""

    name: ClassVar[str] = "mp4"
    summary: ClassVar[str] = "MP4 video of the sketch (OpenCV, mp4v)"
    suffix: ClassVar[str] = ".mp4"
    Options: ClassVar[type] = RasterOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        import cv2

        frames = raster_frames(animation, fps, self.options)
        write_mp4(
            path, (cv2.cvtColor(g, cv2.COLOR_GRAY2RGB) for g in frames), fps, animation.canvas_size
        )


def write_mp4(
    path: os.PathLike[str], frames: Iterable[np.ndarray], fps: float, size: tuple[int, int]
) -> None:
    """Write (H, W, 3) uint8 RGB ``frames`` of ``size`` (W, H) as an mp4v MP4, atomically."""
    import cv2

    with atomic_path(path, keep_suffix=True) as temp:
        writer = cv2.VideoWriter(str(temp), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
        if not writer.isOpened():
            raise DmtError(f"cannot write {str(path)!r}: OpenCV has no mp4v encoder here")
        try:
            for frame in frames:
                writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        finally:
            writer.release()
