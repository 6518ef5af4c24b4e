"""Distance from tile pixels to the nearest segment of a stroke, with an analytic backward.

Forward keeps only what the backward needs: for each (group, pixel) the index of the nearest
segment. The backward recomputes that one segment's closest point, so the saved state is one
integer per pixel instead of every pixel-segment intermediate.
"""

from __future__ import annotations

from typing import Any

import torch

#: Pixel-segment pairs evaluated at once in the forward pass (bounds its temporaries).
CHUNK_ELEMENTS = 1 << 20


def tile_pixels(size: int, device: torch.device, dtype: torch.dtype) -> torch.Tensor:
    """(size * size, 2) pixel offsets (x, y) inside a tile, row-major."""
    ys, xs = torch.meshgrid(
        torch.arange(size, device=device, dtype=dtype),
        torch.arange(size, device=device, dtype=dtype),
        indexing="ij",
    )
    return torch.stack([xs.reshape(-1), ys.reshape(-1)], dim=-1)


def _closest(
    a: torch.Tensor, b: torch.Tensor, p: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """For segments a-b and points p (..., 2), broadcast: the parameter t in [0, 1] of the
    closest point and that point minus p as (dx, dy). Components are kept apart: reductions
    over a size-2 axis are slow."""
    ax, ay, px, py = a[..., 0], a[..., 1], p[..., 0], p[..., 1]
    abx, aby = b[..., 0] - ax, b[..., 1] - ay
    length = (abx * abx + aby * aby).clamp(min=torch.finfo(abx.dtype).tiny)
    t = (((px - ax) * abx + (py - ay) * aby) / length).clamp(0, 1)
    return t, ax + t * abx - px, ay + t * aby - py


class NearestSegmentDistance(torch.autograd.Function):
    """d(g, j) = min over the segments of group g of |pixel j - segment|.

    Inputs: starts, ends (N, 2); table (R, K) segment ids per row (-1 pads); row_group (R,) the
    group of each row; pixels (G, J, 2) pixel coordinates of each group. Output: (G, J)
    distances, differentiable with respect to starts and ends.
    """

    @staticmethod
    def forward(
        ctx: Any,
        starts: torch.Tensor,
        ends: torch.Tensor,
        table: torch.Tensor,
        row_group: torch.Tensor,
        pixels: torch.Tensor,
    ) -> torch.Tensor:
        rows, width = table.shape
        groups, count = pixels.shape[:2]
        per_chunk = max(1, CHUNK_ELEMENTS // max(1, width * count))
        row_best = torch.empty((rows, count), dtype=starts.dtype, device=starts.device)
        row_nearest = torch.empty((rows, count), dtype=torch.long, device=starts.device)
        for first in range(0, rows, per_chunk):
            ids = table[first : first + per_chunk]
            safe = ids.clamp(min=0)
            a, b = starts[safe].unsqueeze(2), ends[safe].unsqueeze(2)  # (r, K, 1, 2)
            p = pixels[row_group[first : first + per_chunk]].unsqueeze(1)  # (r, 1, J, 2)
            _, dx, dy = _closest(a, b, p)
            squared = (dx * dx + dy * dy).masked_fill((ids < 0).unsqueeze(-1), float("inf"))
            value, which = squared.min(dim=1)
            row_best[first : first + per_chunk] = value
            row_nearest[first : first + per_chunk] = ids.gather(1, which)
        if rows == groups:
            best, nearest = row_best, row_nearest
        else:
            # Several rows per group: per pixel, keep the nearest over the group's rows.
            index = row_group.unsqueeze(-1).expand(-1, count)
            best = torch.full(
                (groups, count), float("inf"), dtype=starts.dtype, device=starts.device
            )
            best.scatter_reduce_(0, index, row_best, reduce="amin")
            winner = torch.where(row_best == best[row_group], row_nearest, -1)
            nearest = torch.full((groups, count), -1, dtype=torch.long, device=starts.device)
            nearest.scatter_reduce_(0, index, winner, reduce="amax")
        ctx.save_for_backward(starts, ends, nearest, pixels)
        return best.sqrt()

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        starts, ends, nearest, pixels = ctx.saved_tensors
        t, dx, dy = _closest(starts[nearest], ends[nearest], pixels)  # (G, J)
        distance = torch.sqrt(dx * dx + dy * dy)
        # Envelope theorem: t is optimal, so d depends on a and b only through the closest point.
        scale = torch.where(distance > 0, grad / distance.clamp(min=1e-30), torch.zeros_like(grad))
        pull = torch.stack([dx * scale, dy * scale], dim=-1).reshape(-1, 2)
        flat = nearest.reshape(-1)
        weight = t.reshape(-1, 1)
        grad_starts = torch.zeros_like(starts).index_add_(0, flat, (1 - weight) * pull)
        grad_ends = torch.zeros_like(ends).index_add_(0, flat, weight * pull)
        return grad_starts, grad_ends, None, None, None
