"""The ``soft`` rasterizer: anti-aliased strokes from distances, in pure torch.

Model. A stroke of width w is the set of points within r = w / 2 of its centre line (round caps
and joins). A pixel's ink from one stroke is that band convolved with a smooth pixel filter, a
logistic of scale ``softness * 0.159`` (the standard deviation of a one-pixel box filter), taken
across the line: alpha = s((r - d) / tau) - s((-r - d) / tau) with d the pixel centre's distance
to the centre line and s the logistic function. Strokes then composite as ink = 1 - prod(1 - alpha)
and the image is 1 - ink (white paper, black ink).

Structure. Each cubic is split into line segments at most ``segment_length`` pixels long; the
segments are binned into ``tile`` x ``tile`` pixel tiles they come within reach of; per
(stroke, tile) group the nearest-segment distance of the tile's pixels is computed
(:class:`NearestSegmentDistance`, whose backward keeps one index per pixel). Work and memory
grow with the strokes' length and width, not with canvas area times stroke count.

Coordinates are dmt's: pixel (i, j) has its centre at x = i, y = j.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import torch

from dmt_core.checks import check_shape
from dmt_core.errors import DmtError, ShapeError
from dmt_core.interfaces import BaseRasterizer
from dmt_core.options import option
from dmt_plugins.rasterizers.distance import NearestSegmentDistance, tile_pixels
from dmt_plugins.rasterizers.geometry import bin_into_tiles, flatten

#: Logistic scale with the standard deviation of a one-pixel box filter: sqrt(1/12) * sqrt(3) / pi.
BOX_LOGISTIC_SCALE = math.sqrt(1 / 12) * math.sqrt(3) / math.pi
#: Beyond r + REACH * tau a pixel's alpha is below 1e-5 and is not computed.
REACH = 11.5


@dataclass(frozen=True)
class SoftOptions:
    softness: float = option(
        1.0, "anti-aliasing filter width in pixels (1 = a one-pixel box filter)", minimum=0.05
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
        dtype, device = control_points.dtype, control_points.device
        batch, strokes = bound["B"], bound["S"]
        tau = self.options.softness * BOX_LOGISTIC_SCALE
        radius = widths.to(dtype).clamp(min=0).reshape(-1) / 2  # (B * S,)
        log_paper = torch.zeros(batch * height * width, dtype=dtype, device=device)
        if strokes > 0:
            segments = flatten(control_points, self.options.segment_length)
            margin = radius.detach()[segments.stroke] + REACH * tau + 0.5
            tiles = bin_into_tiles(segments, margin, (height, width), self.options.tile)
            if tiles.stroke.shape[0] > 0:
                offsets = tile_pixels(tiles.size, device, dtype)
                pixels = tiles.origin.to(dtype).unsqueeze(1) + offsets  # (G, J, 2)
                distance = NearestSegmentDistance.apply(
                    segments.starts, segments.ends, tiles.table, tiles.row_group, pixels
                )
                log_clear = self._log_transmittance(distance, radius[tiles.stroke], tau)
                if opacity is not None:
                    o = opacity.to(dtype).clamp(0, 1).reshape(-1)[tiles.stroke].unsqueeze(-1)
                    # log(1 - o * alpha) = log((1 - o) + o * (1 - alpha))
                    log_clear = torch.logaddexp(
                        torch.log1p(-o.clamp(max=1 - 1e-7)),
                        torch.log(o.clamp(min=1e-30)) + log_clear,
                    )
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

    @staticmethod
    def _log_transmittance(
        distance: torch.Tensor, radius: torch.Tensor, tau: float
    ) -> torch.Tensor:
        """log(1 - alpha) with alpha = s((r - d) / tau) - s((-r - d) / tau), computed stably:
        1 - alpha = s((d - r) / tau) + s((-r - d) / tau)."""
        r = radius.unsqueeze(-1)
        return torch.logaddexp(
            torch.nn.functional.logsigmoid((distance - r) / tau),
            torch.nn.functional.logsigmoid((-r - distance) / tau),
        )
