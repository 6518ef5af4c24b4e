"""Priors on the strokes' own shape, beside the paper's three terms (issue 40: against knots)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from dmt_core.errors import DmtError
from dmt_core.interfaces import BaseLoss, LossContext
from dmt_core.options import option

#: Points along each stroke's first cubic at which its length is measured.
LENGTH_SAMPLES = 9


@dataclass(frozen=True)
class ExtentOptions:
    shortest: float = option(
        0.05, "length below which a stroke is pushed longer, in canvas widths", above=0
    )


class ExtentLoss(BaseLoss):
    """Mean over the batch's frames and strokes of relu(1 - L / L_min)^2: L a stroke's length
    (its first cubic, by a polyline of ``LENGTH_SAMPLES`` points), L_min ``shortest`` canvas
    widths. Zero for strokes at least L_min long, so it only keeps strokes from shrinking to
    dots (which the semantic and geometric losses reward where a stroke has nowhere good to go).

    Needs the context's ``control_points`` (B, S, P, 2), in pixels.
    """

    name: ClassVar[str] = "extent"
    summary: ClassVar[str] = "strokes keep a minimum length instead of shrinking to dots"
    Options: ClassVar[type] = ExtentOptions

    def __call__(self, context: LossContext) -> torch.Tensor:
        control = context.control_points
        if control is None:
            raise DmtError("the extent loss needs the context's control_points")
        u = torch.linspace(0, 1, LENGTH_SAMPLES, dtype=control.dtype, device=control.device)
        w = torch.stack([(1 - u) ** 3, 3 * u * (1 - u) ** 2, 3 * u**2 * (1 - u), u**3], dim=-1)
        points = torch.einsum("uk,bskc->bsuc", w, control[:, :, :4])  # (B, S, U, 2)
        length = (points.diff(dim=2).square().sum(-1) + 1e-12).sqrt().sum(-1)  # (B, S)
        shortest = self.options.shortest * float(context.sketch.shape[-1])
        return torch.relu(1 - length / shortest).square().mean()
