"""The yardstick for the soft rasterizer: the same picture, computed the naive way.

Every pixel against every line segment of every stroke (32 per cubic), plain autograd, no
culling. Kept only to measure the soft rasterizer against in the same run.
"""

from __future__ import annotations

import torch

from dmt_plugins.rasterizers.soft import OPAQUE, transmittance

PIECES = 32


def naive_render(
    control_points: torch.Tensor, widths: torch.Tensor, size: tuple[int, int]
) -> torch.Tensor:
    """(B, S, 4, 2) single-cubic strokes, (B, S) widths -> (B, 1, H, W)."""
    height, width = size
    u = torch.linspace(0, 1, PIECES + 1, dtype=control_points.dtype, device=control_points.device)
    weights = torch.stack([(1 - u) ** 3, 3 * u * (1 - u) ** 2, 3 * u**2 * (1 - u), u**3], -1)
    curve = torch.einsum("uk,bskc->bsuc", weights, control_points)  # (B, S, K + 1, 2)
    a, b = curve[:, :, :-1].unsqueeze(3), curve[:, :, 1:].unsqueeze(3)  # (B, S, K, 1, 2)
    ys, xs = torch.meshgrid(
        torch.arange(height, dtype=curve.dtype, device=curve.device),
        torch.arange(width, dtype=curve.dtype, device=curve.device),
        indexing="ij",
    )
    pixels = torch.stack([xs.reshape(-1), ys.reshape(-1)], -1)  # (HW, 2)
    ab = b - a
    t = (((pixels - a) * ab).sum(-1) / (ab * ab).sum(-1).clamp(min=1e-12)).clamp(0, 1)
    distance = (a + t.unsqueeze(-1) * ab - pixels).norm(dim=-1).amin(dim=2)  # (B, S, HW)
    clear = transmittance(distance, widths.unsqueeze(-1) / 2, 1.0)
    log_paper = torch.log(clear.clamp(min=OPAQUE)).sum(1)
    return torch.exp(log_paper).reshape(-1, 1, height, width)
