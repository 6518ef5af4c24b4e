"""Raster exporters: ``gif``, ``mp4`` and ``png`` (a folder of frames), drawn independently of
the differentiable rasterizer (:mod:`dmt_plugins.exporters.frame_based`)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np

from dmt_core.data.animation import SketchAnimation
from dmt_core.data.atomic import atomic_path
from dmt_core.errors import DmtError, InputError
from dmt_core.plugin.options import option
from dmt_plugins.exporters.frame_based import DrawingExporter, DrawingOptions, draw_frames, sample
from dmt_plugins.exporters.reveal import reveal_of
from dmt_plugins.exporters.style import style_of

GIF_MAX_FPS = 50.0  # browsers clamp shorter GIF delays (10 ms) to 100 ms


def gif_durations_cs(frames: int, fps: float) -> list[int]:
    """Per-frame delays in centiseconds whose running sum tracks k * 100 / fps, so the rounding
    error is carried forward instead of piling up (24 fps: 4, 4, 5, 4, 4, 4, ...)."""
    ends = np.floor(np.arange(1, frames + 1) * 100.0 / fps + 0.5).astype(int)
    return np.diff(np.concatenate([[0], ends])).clip(min=1).tolist()


RasterOptions = DrawingOptions


def raster_frames(animation: SketchAnimation, fps: float, options: DrawingOptions):
    """The frames of ``animation`` at ``fps``, drawn as ``options`` say: (H, W) uint8 grey in
    the plain style (black on white), else (H, W, 4) RGBA."""
    style = style_of(animation, options)
    sampled = sample(animation, fps, style.width_scale)
    reveal = reveal_of(sampled.points, fps, options)
    return draw_frames(sampled, animation.canvas_size, reveal, None if style.is_plain else style)


def as_rgb(frame: np.ndarray) -> np.ndarray:
    """A grey (H, W) or RGBA (H, W, 4) frame on a page as (H, W, 3) RGB."""
    return np.repeat(frame[..., None], 3, axis=-1) if frame.ndim == 2 else frame[..., :3]


@dataclass(frozen=True)
class GifOptions(RasterOptions):
    palette: Literal["bilevel", "grey4", "grey16"] = option(
        "bilevel",
        "black ink on white: two colours (smallest), or 4 / 16 grey levels (anti-aliased); "
        "other styles take an adaptive palette",
    )


#: Colours of a styled GIF's adaptive palette (the page, the inks and their blends).
STYLED_GIF_COLOURS = 64


def gif_image(frame: np.ndarray, levels: int):
    """One GIF frame: grey (H, W) quantised to ``levels`` grey levels (2: black and white),
    or RGBA (H, W, 4) to an adaptive palette, pixels under half covered where the page is
    transparent made the transparent index."""
    from PIL import Image

    if frame.ndim == 3:
        image = Image.fromarray(frame[..., :3]).quantize(STYLED_GIF_COLOURS - 1)
        if frame[..., 3].min() < 255:  # a transparent page: one more index, the last
            indices = np.asarray(image).copy()
            indices[frame[..., 3] < 128] = STYLED_GIF_COLOURS - 1
            used = 3 * (STYLED_GIF_COLOURS - 1)
            quantised = image.getpalette()
            assert quantised is not None  # a quantised image has a palette
            palette = [*(quantised + [0] * used)[:used], 255, 255, 255]
            image = Image.fromarray(indices, "P")
            image.putpalette(palette)
            image.info["transparency"] = STYLED_GIF_COLOURS - 1
        return image
    if levels == 2:
        return Image.fromarray(frame).point(lambda v: 255 if v >= 128 else 0).convert("1")
    step = 255 / (levels - 1)
    quantised = (np.round(frame / step) * step).astype(np.uint8)
    return Image.fromarray(quantised).convert("P", palette=Image.Palette.ADAPTIVE, colors=levels)


class GifExporter(DrawingExporter):
    """An animated GIF, looping forever; frame rates above 50 are resampled to 50."""

    name: ClassVar[str] = "gif"
    summary: ClassVar[str] = "animated GIF, looping, exact frame timing, compact palette"
    suffix: ClassVar[str] = ".gif"
    Options: ClassVar[type] = GifOptions

    def check(self, animation: SketchAnimation, fps: float) -> None:
        super().check(animation, min(float(fps), GIF_MAX_FPS))

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        rate = min(float(fps), GIF_MAX_FPS)
        levels = {"bilevel": 2, "grey4": 4, "grey16": 16}[self.options.palette]
        images = [
            gif_image(frame, levels) for frame in raster_frames(animation, rate, self.options)
        ]
        transparent = "transparency" in images[0].info
        with atomic_path(path, keep_suffix=True) as temp:
            images[0].save(
                temp,
                save_all=True,
                append_images=images[1:],
                loop=0,
                duration=[10 * d for d in gif_durations_cs(len(images), rate)],
                # A transparent page is cleared between frames, else frames would pile up.
                disposal=2 if transparent else 1,
            )


class PngFramesExporter(DrawingExporter):
    """A folder of PNG frames, ``frame_00000.png`` ..., anti-aliased: grey for black ink on
    white, else RGB (RGBA on a transparent page)."""

    name: ClassVar[str] = "png"
    summary: ClassVar[str] = "a folder of anti-aliased PNG frames"
    suffix: ClassVar[str] = ""
    stem: ClassVar[str] = "sketch-png"
    Options: ClassVar[type] = RasterOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        from PIL import Image

        with atomic_path(path, directory=True) as folder:
            for k, frame in enumerate(raster_frames(animation, fps, self.options)):
                if frame.ndim == 3 and frame[..., 3].min() == 255:
                    frame = frame[..., :3]
                Image.fromarray(frame).save(Path(folder) / f"frame_{k:05d}.png", optimize=True)


class Mp4Exporter(DrawingExporter):
    """An MP4 video (OpenCV, mp4v codec)."""

    name: ClassVar[str] = "mp4"
    summary: ClassVar[str] = "MP4 video of the sketch (OpenCV, mp4v)"
    suffix: ClassVar[str] = ".mp4"
    Options: ClassVar[type] = RasterOptions

    def validate(self) -> None:
        super().validate()
        if self.options.background == "transparent":
            raise InputError(
                "an MP4 has no transparency; give the mp4 exporter a page colour "
                "(-O exporter.mp4.background=#RRGGBB) or use png, gif, svg or lottie"
            )

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        frames = raster_frames(animation, fps, self.options)
        write_mp4(path, (as_rgb(frame) for frame in frames), fps, animation.canvas_size)


def write_mp4(
    path: os.PathLike[str], frames: Iterable[np.ndarray], fps: float, size: tuple[int, int]
) -> None:
    """Write (H, W, 3) uint8 RGB ``frames`` of ``size`` (W, H) as an mp4v MP4, atomically."""
    import cv2

    with atomic_path(path, keep_suffix=True) as temp:
        fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]  # not in the stubs
        writer = cv2.VideoWriter(str(temp), fourcc, fps, size)
        if not writer.isOpened():
            raise DmtError(f"cannot write {str(path)!r}: OpenCV has no mp4v encoder here")
        try:
            for frame in frames:
                writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        finally:
            writer.release()
