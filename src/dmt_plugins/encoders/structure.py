"""The ``kornia`` encoder: what a sketch and a photo of one object share, without any weights.

A sketch shares an object's structure, not its pixels: where its contours run and which way.
The encoder turns an image into a line drawing first (a difference of Gaussians, soft-
thresholded, as XDoG does), so photo edges and drawn strokes look alike, then measures oriented
line energy at several scales (unsigned orientation, 8 bins, smooth assignment), normalised by
its local mean so that a faint photo edge and a bold stroke weigh alike:

- ``layers``: the oriented energy maps at 1/4 and 1/8 of the input size, (B, 8 x scales, h, w),
  kept spatial for the geometric loss;
- ``embedding``: the same energy pooled over a spatial pyramid (1 x 1, 2 x 2, 4 x 4, 8 x 8
  cells), each level square-rooted (a Hellinger map, so dominant cells do not drown the rest)
  and L2-normalised, then concatenated and normalised, for the semantic loss's cosine distance.
  The coarse levels tolerate a hand's misalignment, the fine ones tell poses apart.

Everything is differentiable torch and runs on the input's device. The blurs and the Sobel
gradient are kornia's kernels and borders applied as matrix products (``separable``), whose
backward is as cheap as their forward.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import torch

from dmt_core.plugin.interfaces import BaseEncoder, Encoding
from dmt_core.plugin.options import option
from dmt_core.shape_checks import check_shape
from dmt_plugins.encoders.orientation import oriented_energy
from dmt_plugins.encoders.separable import (
    SOBEL_DIFFERENCE,
    SOBEL_SMOOTHING,
    box_kernel,
    filter_separable,
    gaussian_kernel,
)


@dataclass(frozen=True)
class StructureOptions:
    size: int = option(224, "input size the images are resized to (square)", minimum=32)
    scales: tuple[float, ...] = option((1.0, 2.0, 4.0), "Gaussian scales of the line detector, px")
    orientations: int = option(8, "orientation bins (unsigned, over 180 degrees)", minimum=2)
    pyramid: tuple[int, ...] = option((1, 2, 4, 8), "pooling grids of the embedding, cells a side")
    sharpness: float = option(8.0, "XDoG soft-threshold steepness", minimum=0.1)


class StructureEncoder(BaseEncoder):
    """Multi-scale oriented line energy; see the module."""

    name: ClassVar[str] = "kornia"
    summary: ClassVar[str] = (
        "offline structure encoder: multi-scale oriented edge energy (kornia), no weights"
    )
    Options: ClassVar[type] = StructureOptions

    @property
    def prefers_drawings(self) -> bool:
        """Line energy is strongest on texture (fur, folds, faces): shown the photo, the
        strokes knot there; shown the shape drawing, they draw the outline and structure."""
        return True

    @property
    def input_size(self) -> tuple[int, int]:
        """(H, W) the encoder works at."""
        return (self.options.size, self.options.size)

    def at_size(self, size: int) -> StructureEncoder:
        """The same encoder at ``size`` px: its maps are smaller, its embedding (pooled over
        the same grids) as wide."""
        return StructureEncoder(dataclasses.replace(self.options, size=size))

    def encode(self, images: torch.Tensor) -> Encoding:
        """(B, 3, H, W) in [0, 1] -> Encoding; differentiable with respect to ``images``."""
        import kornia

        check_shape(images, ("B", 3, "H", "W"), "images")
        o = self.options
        if tuple(images.shape[-2:]) != self.input_size:
            images = torch.nn.functional.interpolate(
                images, size=self.input_size, mode="bilinear", align_corners=False, antialias=True
            )
        grey = kornia.color.rgb_to_grayscale(images)
        # Each scale's energy is pooled before the scales are joined: the full-size maps are
        # never copied into one (B, K x scales, H, W) tensor (nor its gradient split back).
        quarter = torch.cat(
            [torch.nn.functional.avg_pool2d(self._oriented_lines(grey, s), 4) for s in o.scales],
            dim=1,
        )  # (B, K x scales, H / 4, W / 4)
        eighth = torch.nn.functional.avg_pool2d(quarter, 2)
        # The pyramid pools the quarter map: the same means as pooling the full map when the
        # size is a multiple of 4 x the finest grid (224, 128, 96 at 8 cells), and its backward
        # does not touch a full-size (B, K x scales, H, W) gradient once per level.
        levels = [
            torch.nn.functional.normalize(
                torch.sqrt(
                    torch.nn.functional.adaptive_avg_pool2d(quarter, cells).flatten(1) + 1e-8
                ),
                dim=1,
            )
            for cells in o.pyramid
        ]
        embedding = torch.nn.functional.normalize(torch.cat(levels, dim=1), dim=1)
        return Encoding(embedding, (quarter, eighth))

    def _oriented_lines(self, grey: torch.Tensor, sigma: float) -> torch.Tensor:
        o = self.options
        taps = 2 * math.ceil(3 * sigma * 1.6) + 1
        fine_kernel = gaussian_kernel(taps, sigma)
        coarse_kernel = gaussian_kernel(taps, 1.6 * sigma)
        fine = filter_separable(grey, fine_kernel, fine_kernel, "reflect")
        coarse = filter_separable(grey, coarse_kernel, coarse_kernel, "reflect")
        # Dark lines on light ground respond positively; the soft threshold makes a line drawing.
        response = o.sharpness * (coarse - fine) / (0.02 + coarse.detach() * 0.05) - 2
        # Clamped before the sigmoid: beyond +-20 it is flat to 2e-9 anyway, and its tails of
        # 1e-23 made the gradients below subnormal floats (slow on CPUs, and overflowing).
        lines = torch.sigmoid(response.clamp(-20, 20))
        gx = filter_separable(lines, SOBEL_SMOOTHING, SOBEL_DIFFERENCE, "replicate")
        gy = filter_separable(lines, SOBEL_DIFFERENCE, SOBEL_SMOOTHING, "replicate")
        # Votes from the gradient's components, not atan2, whose backward divides by
        # gx^2 + gy^2 and overflows where a saturated line drawing leaves tiny gradients.
        energy = oriented_energy(gx, gy, o.orientations)  # (B, K, H, W)
        local = filter_separable(
            energy.sum(1, keepdim=True), box_kernel(15), box_kernel(15), "reflect"
        )
        # One reciprocal of the (B, 1, H, W) local mean, then a product over the K channels
        # (a division per channel costs more on CPU).
        return energy * (1.0 / (local + 0.05))
