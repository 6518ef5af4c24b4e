"""The raster exporters' painter: styled strokes composited in drawing order.

Each stroke is drawn with Pillow, 4x supersampled, as exact quadrilaterals along its polyline
(Pillow's own wide lines come out thin on diagonals), with discs at its vertices for round
joins, bevel triangles for bevel and miter joins (the polyline's 24 pieces per cubic turn by
fractions of a degree; only corners between cubics would show a miter, and there the raster
bevels), and round, square or butt caps; then box-filtered down inside its own bounding box
and composited over the page with its colour and opacity. Deliberately not the differentiable
rasterizer, so that exported pictures are a second opinion on the optimised strokes.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from dmt_plugins.exporters.style import Style

SUPERSAMPLE = 4


def paint_frame(
    points: np.ndarray,
    widths: np.ndarray,
    size: tuple[int, int],
    style: Style,
    drawn: np.ndarray | None = None,
) -> np.ndarray:
    """(S, P, 2) strokes with (S,) widths -> (H, W, 4) uint8 RGBA (alpha 255 on a page, the
    ink's cover where the page is transparent); ``drawn`` (S,): the share of each stroke's
    length to draw (a reveal), else all of it."""
    from dmt_plugins.exporters.centre_lines import polyline
    from dmt_plugins.exporters.reveal import cut

    width, height = size
    premultiplied = np.zeros((height, width, 3))
    alpha = np.zeros((height, width))
    if style.background is not None:
        premultiplied[:] = style.background
        alpha[:] = 1.0
    shares = np.ones(len(points)) if drawn is None else drawn
    for s, (stroke, stroke_width, share) in enumerate(zip(points, widths, shares, strict=True)):
        if stroke_width <= 0 or share <= 0:
            continue
        box, cover = stroke_cover(cut(polyline(stroke), share), stroke_width, style, size)
        if cover is None:
            continue
        x0, y0, x1, y1 = box
        a = cover * style.opacity
        region = (slice(y0, y1), slice(x0, x1))
        premultiplied[region] = premultiplied[region] * (1 - a[..., None]) + a[..., None] * (
            style.colours[s].astype(np.float64)
        )
        alpha[region] = alpha[region] * (1 - a) + a
    colour = premultiplied / np.maximum(alpha, 1e-12)[..., None]
    rgba = np.concatenate([colour, 255 * alpha[..., None]], axis=-1)
    return np.rint(np.clip(rgba, 0, 255)).astype(np.uint8)


def stroke_cover(
    line: np.ndarray, stroke_width: float, style: Style, size: tuple[int, int]
) -> tuple[tuple[int, int, int, int], np.ndarray | None]:
    """The (M, 2) polyline's coverage in [0, 1] inside its pixel box (x0, y0, x1, y1), clipped
    to the frame; None where it misses the frame."""
    from PIL import Image, ImageDraw

    width, height = size
    reach = stroke_width / 2 + 2
    x0, y0 = (max(0, int(np.floor(line[:, i].min() - reach))) for i in (0, 1))
    x1 = min(width, int(np.ceil(line[:, 0].max() + reach)) + 1)
    y1 = min(height, int(np.ceil(line[:, 1].max() + reach)) + 1)
    if x1 <= x0 or y1 <= y0:
        return (x0, y0, x1, y1), None
    canvas = Image.new("L", ((x1 - x0) * SUPERSAMPLE, (y1 - y0) * SUPERSAMPLE), 0)
    draw = ImageDraw.Draw(canvas)
    ss = (line - (x0, y0) + 0.5) * SUPERSAMPLE - 0.5
    # Pillow fills polygon and ellipse boundaries inclusively: a quarter subpixel comes off.
    radius = max(0.5, stroke_width * SUPERSAMPLE / 2 - 0.25)
    _draw_stroke(draw, ss, radius, style.cap, style.join)
    small = canvas.resize((x1 - x0, y1 - y0), Image.Resampling.BOX)
    return (x0, y0, x1, y1), np.asarray(small, dtype=np.float64) / 255.0


def _draw_stroke(draw, line: np.ndarray, radius: float, cap: str, join: str) -> None:
    direction = np.diff(line, axis=0)
    length = np.linalg.norm(direction, axis=1, keepdims=True)
    unit = direction / np.maximum(length, 1e-9)
    normal = np.stack([-unit[:, 1], unit[:, 0]], -1) * radius
    if cap == "square":  # the ends pushed out by the half-width
        line = line.copy()
        line[0] -= unit[0] * radius
        line[-1] += unit[-1] * radius
    for (a, b), n in zip(itertools.pairwise(line), normal, strict=True):
        draw.polygon([tuple(a + n), tuple(b + n), tuple(b - n), tuple(a - n)], fill=255)
    if join == "round":
        for x, y in line[1:-1]:
            draw.ellipse([x - radius, y - radius, x + radius, y + radius], fill=255)
    else:
        for k in range(1, len(line) - 1):
            v, before, after = line[k], normal[k - 1], normal[k]
            for sign in (1, -1):
                draw.polygon(
                    [tuple(v), tuple(v + sign * before), tuple(v + sign * after)], fill=255
                )
    if cap == "round":
        for x, y in (line[0], line[-1]):
            draw.ellipse([x - radius, y - radius, x + radius, y + radius], fill=255)
