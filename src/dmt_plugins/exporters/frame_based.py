"""What every frame-based exporter needs: the animation sampled at the output frame rate, the
strokes' names, and an independent raster of it (:mod:`.paint`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dmt_core.data.animation import SketchAnimation
from dmt_core.plugin.interfaces import BaseExporter
from dmt_plugins.exporters.reveal import RevealOptions
from dmt_plugins.exporters.style import StyleOptions, check_style

if TYPE_CHECKING:
    from dmt_plugins.exporters.reveal import Reveal
    from dmt_plugins.exporters.style import Style


@dataclass(frozen=True)
class Sampled:
    """The animation at an output frame rate.

    Attributes:
        times: (K,) normalised times of the K output frames.
        points: (K, S, P, 2) control points, dmt pixels (centres at integers).
        widths: (K, S) stroke widths in pixels.
        fps: the output frame rate.
        loop: the animation loops: the frame after the last is the first (t = 1 is t = 0).
    """

    times: np.ndarray
    points: np.ndarray
    widths: np.ndarray
    fps: float
    loop: bool = False

    @property
    def frames(self) -> int:
        return int(self.times.shape[0])

    def through_seam(self) -> tuple[np.ndarray, np.ndarray]:
        """Points (K', S, P, 2) and widths (K', S) to interpolate between keyframes: for a
        loop, the K frames and the first again at frame K (t = 1, where the loop restarts),
        so a player eases into the seam instead of holding the last frame; else the K
        frames."""
        if not self.loop:
            return self.points, self.widths
        return (
            np.concatenate([self.points, self.points[:1]]),
            np.concatenate([self.widths, self.widths[:1]]),
        )


def sample(animation: SketchAnimation, fps: float, width_scale: float = 1.0) -> Sampled:
    """The animation at ``fps``, its widths times ``width_scale`` (a style's)."""
    times = animation.frame_times(fps)
    points, widths = animation.control_points(times), animation.widths_at(times) * width_scale
    return Sampled(times, points, widths, float(fps), animation.loops)


@dataclass(frozen=True)
class DrawingOptions(StyleOptions, RevealOptions):
    """What every exporter that draws strokes takes: a style (:mod:`.style`) and a draw-on
    reveal (:mod:`.reveal`)."""


class DrawingExporter(BaseExporter):
    """What the exporters that draw strokes share: their style checked before any work
    (:func:`.style.check_style`), and a reveal refused where it would not end within the
    animation played at ``fps``."""

    def validate(self) -> None:
        check_style(self.options)

    def check(self, animation: SketchAnimation, fps: float) -> None:
        from dmt_plugins.exporters.reveal import check_reveal

        check_reveal(animation.num_strokes, animation.num_frames_at(fps), fps, self.options)


def stroke_name(index: int, count: int) -> str:
    """The name of stroke ``index`` (0-based) of ``count`` in the files (a Lottie layer, an SVG
    element's id with the space as a hyphen): ``stroke 01`` ..., numbered from 1 and zero-padded
    to the count's digits (at least two), so names sort as the strokes draw."""
    return f"stroke {index + 1:0{max(2, len(str(count)))}d}"


def draw_frame(
    points: np.ndarray,
    widths: np.ndarray,
    size: tuple[int, int],
    drawn: np.ndarray | None = None,
) -> np.ndarray:
    """(S, P, 2) strokes with (S,) widths -> (H, W) uint8 grey, 255 = paper, black ink
    (:func:`.paint.paint_frame` in the plain style); ``drawn`` (S,): the share of each
    stroke's length to draw (a reveal), else all of it."""
    from dmt_plugins.exporters.paint import paint_frame
    from dmt_plugins.exporters.style import plain_style

    return paint_frame(points, widths, size, plain_style(len(points)), drawn)[..., 0]


def draw_frames(
    sampled: Sampled,
    size: tuple[int, int],
    reveal: Reveal | None = None,
    style: Style | None = None,
):
    """Yield every output frame: (H, W) uint8 grey (black on white), or with ``style``
    (:mod:`.style`) (H, W, 4) RGBA; each stroke as far as ``reveal`` has drawn it."""
    from dmt_plugins.exporters.paint import paint_frame

    for k in range(sampled.frames):
        drawn = None if reveal is None else reveal.drawn(k)
        if style is None:
            yield draw_frame(sampled.points[k], sampled.widths[k], size, drawn)
        else:
            yield paint_frame(sampled.points[k], sampled.widths[k], size, style, drawn)
