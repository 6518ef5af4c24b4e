"""What every frame-based exporter needs: the animation sampled at the output frame rate, the
strokes' names, and an independent raster of it.

The raster is drawn with Pillow (4x supersampled polylines, round caps and joins, box-filtered
down), deliberately not with the differentiable rasterizer, so that exported pictures are a
second opinion on the optimised strokes rather than a copy of them.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dmt_core.animation import SketchAnimation

if TYPE_CHECKING:
    from dmt_plugins.exporters.reveal import Reveal

SUPERSAMPLE = 4
PIECES_PER_CUBIC = 24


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


def sample(animation: SketchAnimation, fps: float) -> Sampled:
    times = animation.frame_times(fps)
    points, widths = animation.control_points(times), animation.widths_at(times)
    return Sampled(times, points, widths, float(fps), animation.loops)


def stroke_name(index: int, count: int) -> str:
    """The name of stroke ``index`` (0-based) of ``count`` in the files (a Lottie layer, an SVG
    element's id with the space as a hyphen): ``stroke 01`` ..., numbered from 1 and zero-padded
    to the count's digits (at least two), so names sort as the strokes draw."""
    return f"stroke {index + 1:0{max(2, len(str(count)))}d}"


def polyline(points: np.ndarray) -> np.ndarray:
    """(P, 2) control points of a cubic chain -> (M, 2) points along it."""
    u = np.linspace(0, 1, PIECES_PER_CUBIC + 1)[:, None]
    basis = np.hstack([(1 - u) ** 3, 3 * u * (1 - u) ** 2, 3 * u**2 * (1 - u), u**3])
    pieces = [basis @ points[3 * k : 3 * k + 4] for k in range((len(points) - 1) // 3)]
    return np.concatenate([pieces[0]] + [p[1:] for p in pieces[1:]])


def draw_frame(
    points: np.ndarray,
    widths: np.ndarray,
    size: tuple[int, int],
    drawn: np.ndarray | None = None,
) -> np.ndarray:
    """(S, P, 2) strokes with (S,) widths -> (H, W) uint8 grey, 255 = paper, black ink;
    ``drawn`` (S,): the share of each stroke's length to draw (a reveal), else all of it."""
    from PIL import Image, ImageDraw

    from dmt_plugins.exporters.reveal import cut

    width, height = size
    shares = np.ones(len(points)) if drawn is None else drawn
    canvas = Image.new("L", (width * SUPERSAMPLE, height * SUPERSAMPLE), 255)
    draw = ImageDraw.Draw(canvas)
    for stroke, stroke_width, share in zip(points, widths, shares, strict=True):
        if stroke_width <= 0 or share <= 0:
            continue
        line = (cut(polyline(stroke), share) + 0.5) * SUPERSAMPLE - 0.5
        # Pillow fills polygon and ellipse boundaries inclusively: a quarter subpixel comes off.
        radius = max(0.5, stroke_width * SUPERSAMPLE / 2 - 0.25)
        # Each piece as an exact capsule (Pillow's own wide lines come out thin on diagonals).
        direction = np.diff(line, axis=0)
        length = np.linalg.norm(direction, axis=1, keepdims=True)
        normal = (
            np.stack([-direction[:, 1], direction[:, 0]], -1) / np.maximum(length, 1e-9) * radius
        )
        for (a, b), n in zip(itertools.pairwise(line), normal, strict=True):
            draw.polygon([tuple(a + n), tuple(b + n), tuple(b - n), tuple(a - n)], fill=0)
        for x, y in line:
            draw.ellipse([x - radius, y - radius, x + radius, y + radius], fill=0)
    small = canvas.resize((width, height), Image.Resampling.BOX)
    return np.asarray(small, dtype=np.uint8)


def draw_frames(sampled: Sampled, size: tuple[int, int], reveal: Reveal | None = None):
    """Yield the (H, W) uint8 grey raster of every output frame (as far as ``reveal`` has
    drawn each stroke)."""
    for k in range(sampled.frames):
        drawn = None if reveal is None else reveal.drawn(k)
        yield draw_frame(sampled.points[k], sampled.widths[k], size, drawn)
