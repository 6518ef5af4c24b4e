"""The ``soft`` rasterizer: anti-aliased strokes from distances, in pure torch.

Model. A stroke of width w is the set of points within r = w / 2 of its centre line (round caps
and joins). A pixel's ink from one stroke is that band convolved, across the line, with a tent
filter of half-width ``softness`` (a one-pixel box convolved with itself):
alpha = T((r - d) / f) - T((-r - d) / f), with d the pixel centre's distance to the centre line,
f = softness and T the tent's integral (0 below -1, (x + 1)^2 / 2, 1 - (1 - x)^2 / 2, 1 above 1).
With f = 1 the tents of neighbouring pixels sum to one, so the ink of a line summed across it
equals its width exactly, even for lines thinner than a pixel; alpha is C1 in d and exactly zero
beyond r + f, so culling changes nothing. Strokes composite as ink = 1 - prod(1 - alpha), summed
in log space, and the image is 1 - ink (white paper, black ink).

Structure. Each cubic is split into line segments at most ``segment_length`` pixels long; the
segments are binned into ``tile`` x ``tile`` pixel tiles they come within reach of; per
(stroke, tile) group the nearest-segment distance of the tile's pixels is computed
(:class:`NearestSegmentDistance`, whose backward keeps one index per pixel). Work and memory
grow with the strokes' length and width, not with canvas area times stroke count.

Coordinates are dmt's: pixel (i, j) has its centre at x = i, y = j.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import torch

from dmt_core.errors import DmtError, ShapeError
from dmt_core.plugin.interfaces import BaseRasterizer
from dmt_core.plugin.options import option
from dmt_core.shape_checks import check_shape
from dmt_plugins.rasterizers.distance import NearestSegmentDistance, tile_pixels
from dmt_plugins.rasterizers.geometry import bin_into_tiles, flatten

#: Transmittance below this counts as fully inked (keeps the log finite, its gradient zero).
OPAQUE = 1e-12


@dataclass(frozen=True)
class SoftOptions:
    softness: float = option(
        1.0, "anti-aliasing tent filter half-width in pixels (1 keeps line ink exact)", minimum=0.05
    )
    segment_length: float = option(
        2.0, "longest line piece a cubic is split into, pixels", minimum=0.1, maximum=64
    )
    tile: int = option(8, "tile side in pixels for culling", minimum=2, maximum=128)
    channels: Literal[1, 3] = option(1, "output channels: 1 (grey) or 3 (RGB)")


class SoftRasterizer(BaseRasterizer):
    """Differentiable, anti-aliased rendering of open cubic Bezier strokes (see the module)."""

    name: ClassVar[str] = "soft"
    summary: ClassVar[str] = (
        "pure-torch anti-aliased differentiable stroke rasterizer, tiled, CPU and CUDA"
    )
    Options: ClassVar[type] = SoftOptions

    def render(
        self,
        control_points: torch.Tensor,
        widths: torch.Tensor,
        size: tuple[int, int],
        opacity: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Render strokes onto white paper.

        Args:
            control_points: (B, S, P, 2) control points in pixels, P = 3k + 1 (k cubic pieces).
            widths: (B, S) full stroke widths in pixels (negative widths count as 0).
            size: (H, W) of the output.
            opacity: optional (B, S) stroke opacities in [0, 1].

        Returns:
            (B, C, H, W) images in [0, 1] in the control points' dtype, 1 = paper, 0 = ink;
            C = ``options.channels``.
        """
        bound, (height, width) = _checked(control_points, widths, size, opacity)
        dtype, device = control_points.dtype, control_points.device
        batch, strokes = bound["B"], bound["S"]
        reach = self.options.softness
        radius = widths.to(dtype).clamp(min=0).reshape(-1) / 2  # (B * S,)
        log_paper = torch.zeros(batch * height * width, dtype=dtype, device=device)
        if strokes > 0:
            segments = flatten(control_points, self.options.segment_length)
            margin = radius.detach()[segments.stroke] + reach
            tiles = bin_into_tiles(segments, margin, (height, width), self.options.tile)
            if tiles.stroke.shape[0] > 0:
                offsets = tile_pixels(tiles.size, device, dtype)
                pixels = tiles.origin.to(dtype).unsqueeze(1) + offsets  # (G, J, 2)
                distance = NearestSegmentDistance.apply(
                    segments.starts, segments.ends, tiles.table, tiles.row_group, pixels
                )
                clear = transmittance(distance, radius[tiles.stroke].unsqueeze(-1), reach)
                if opacity is not None:
                    o = opacity.to(dtype).clamp(0, 1).reshape(-1)[tiles.stroke].unsqueeze(-1)
                    clear = (1 - o) + o * clear  # 1 - o * alpha
                log_clear = torch.log(clear.clamp(min=OPAQUE))
                x, y = pixels[..., 0].long(), pixels[..., 1].long()
                inside = (x < width) & (y < height)
                image_index = torch.div(tiles.stroke, strokes, rounding_mode="floor").unsqueeze(-1)
                flat = (image_index * height + y.clamp(max=height - 1)) * width + x.clamp(
                    max=width - 1
                )
                contribution = torch.where(inside, log_clear, torch.zeros_like(log_clear))
                log_paper = log_paper.index_add(0, flat.reshape(-1), contribution.reshape(-1))
        image = torch.exp(log_paper).reshape(batch, 1, height, width)
        if self.options.channels == 3:
            image = image.expand(batch, 3, height, width)
        return image


def tent_integral(x: torch.Tensor) -> torch.Tensor:
    """The integral of the unit tent filter (support [-1, 1]) from -inf to x: C1, piecewise
    quadratic."""
    x = x.clamp(-1, 1)
    return torch.where(x < 0, 0.5 * (x + 1) ** 2, 1 - 0.5 * (1 - x) ** 2)


def transmittance(distance: torch.Tensor, radius: torch.Tensor, softness: float) -> torch.Tensor:
    """1 - alpha for pixels at ``distance`` from a centre line of half-width ``radius``:
    T((d - r) / f) + T((-r - d) / f), using 1 - T(x) = T(-x)."""
    return tent_integral((distance - radius) / softness) + tent_integral(
        (-radius - distance) / softness
    )


def _checked(
    control_points: torch.Tensor,
    widths: torch.Tensor,
    size: tuple[int, int],
    opacity: torch.Tensor | None,
) -> tuple[dict[str, int], tuple[int, int]]:
    """:meth:`SoftRasterizer.render`'s arguments checked: the bound dimensions and (H, W).

    Raises:
        ShapeError: shapes that do not agree. DmtError: a size or values it cannot render.
    """
    bound = check_shape(control_points, ("B", "S", "P", 2), "control_points")
    check_shape(widths, ("B", "S"), "widths", bound)
    if bound["P"] % 3 != 1:
        raise ShapeError("control_points", ("B", "S", "3k+1", 2), tuple(control_points.shape))
    if opacity is not None:
        check_shape(opacity, ("B", "S"), "opacity", bound)
    height, width = (int(s) for s in size)
    if height <= 0 or width <= 0:
        raise DmtError(f"render size must be positive (H, W), got {tuple(size)}")
    if not bool(torch.isfinite(control_points).all() and torch.isfinite(widths).all()):
        raise DmtError("render: control points and widths must be finite (no NaN or Inf)")
    return bound, (height, width)
