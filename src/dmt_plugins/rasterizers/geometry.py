"""Turning cubic Bezier strokes into short line segments, and binning those into tiles.

Everything here but the segment end points is integer bookkeeping computed without gradients;
the end points are differentiable functions of the control points.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

#: Most line segments one cubic is split into (bounds the work of a diverging curve).
MAX_PIECES_PER_CUBIC = 4096


@dataclass(frozen=True)
class Segments:
    """N line segments of all strokes of a batch.

    Attributes:
        starts, ends: (N, 2) end points in pixels, differentiable.
        stroke: (N,) the stroke each belongs to, as ``b * S + s``.
    """

    starts: torch.Tensor
    ends: torch.Tensor
    stroke: torch.Tensor


@dataclass(frozen=True)
class Tiles:
    """(stroke, tile) groups: which segments of which stroke reach which tile.

    A group's segments are stored in rows of at most ``width`` ids (sub-groups), so that one
    crowded tile (a loop, a cusp) does not pad every other group to its size.

    Attributes:
        table: (R, width) segment ids per row, -1 where padded.
        row_group: (R,) the group each row belongs to.
        stroke: (G,) each group's stroke (``b * S + s``).
        origin: (G, 2) pixel (x, y) of the group's tile's top-left pixel.
        size: tile side in pixels.
    """

    table: torch.Tensor
    row_group: torch.Tensor
    stroke: torch.Tensor
    origin: torch.Tensor
    size: int


_CUBIC = torch.tensor(
    [[-1.0, 3.0, -3.0, 1.0], [3.0, -6.0, 3.0, 0.0], [-3.0, 3.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]
)


def flatten(control_points: torch.Tensor, max_length: float) -> Segments:
    """Split each cubic of (B, S, P, 2) strokes into pieces at most ``max_length`` pixels long
    (measured along the control polygon, an upper bound of the arc length)."""
    batch, strokes, points, _ = control_points.shape
    per_stroke = (points - 1) // 3
    index = torch.arange(per_stroke, device=control_points.device)
    rows = 3 * index.unsqueeze(1) + torch.arange(4, device=control_points.device)  # (k, 4)
    cubics = control_points[:, :, rows].reshape(-1, 4, 2)  # (C, 4, 2)
    cubic_stroke = torch.arange(batch * strokes, device=control_points.device).repeat_interleave(
        per_stroke
    )
    with torch.no_grad():
        polygon = (cubics[:, 1:] - cubics[:, :-1]).norm(dim=-1).sum(-1)
        pieces = torch.ceil(polygon / max_length).clamp(1, MAX_PIECES_PER_CUBIC).long()
        counts = pieces + 1
        sample_cubic = torch.repeat_interleave(
            torch.arange(cubics.shape[0], device=cubics.device), counts
        )
        first = torch.cumsum(counts, 0) - counts
        local = torch.arange(sample_cubic.shape[0], device=cubics.device) - first[sample_cubic]
        u = (local / pieces[sample_cubic]).to(control_points.dtype)
        powers = torch.stack([u**3, u**2, u, torch.ones_like(u)], dim=-1)
        weights = powers @ _CUBIC.to(powers)  # (n, 4) cubic Bernstein weights
        is_start = local < pieces[sample_cubic]
        start_index = is_start.nonzero().squeeze(-1)
    samples = torch.einsum("nk,nkc->nc", weights, cubics[sample_cubic])
    return Segments(
        starts=samples[start_index],
        ends=samples[start_index + 1],
        stroke=cubic_stroke[sample_cubic[start_index]],
    )


@torch.no_grad()
def bin_into_tiles(
    segments: Segments, margin: torch.Tensor, size: tuple[int, int], tile: int, width: int = 8
) -> Tiles:
    """Group segments by (stroke, tile) for every tile within ``margin`` (N,) pixels of them."""
    height, canvas_width = size
    device = segments.starts.device
    columns, rows = -(-canvas_width // tile), -(-height // tile)
    low = torch.minimum(segments.starts, segments.ends) - margin.unsqueeze(-1)
    high = torch.maximum(segments.starts, segments.ends) + margin.unsqueeze(-1)
    limit = torch.tensor([canvas_width - 1, height - 1], device=device, dtype=low.dtype)
    first_pixel = torch.ceil(low).clamp(min=0)
    last_pixel = torch.minimum(torch.floor(high), limit)
    first_tile = torch.div(first_pixel, tile, rounding_mode="floor").long()
    last_tile = torch.div(last_pixel, tile, rounding_mode="floor").long()
    extent = (last_tile - first_tile + 1).clamp(min=0)
    extent = torch.where((first_pixel <= last_pixel).all(-1, keepdim=True), extent, 0)
    counts = extent[:, 0] * extent[:, 1]
    pair_segment = torch.repeat_interleave(torch.arange(counts.shape[0], device=device), counts)
    if pair_segment.numel() == 0:
        none = torch.zeros(0, dtype=torch.long, device=device)
        return Tiles(none.view(0, 1), none, none, none.view(0, 2), tile)
    offsets = torch.cumsum(counts, 0) - counts
    local = torch.arange(pair_segment.shape[0], device=device) - offsets[pair_segment]
    span = extent[pair_segment, 0]
    tile_x = first_tile[pair_segment, 0] + local % span
    tile_y = first_tile[pair_segment, 1] + torch.div(local, span, rounding_mode="floor")
    tiles_per_image = columns * rows
    key = segments.stroke[pair_segment] * tiles_per_image + tile_y * columns + tile_x
    key, order = torch.sort(key, stable=True)
    pair_segment = pair_segment[order]
    group_key, group_of_pair, group_size = torch.unique_consecutive(
        key, return_inverse=True, return_counts=True
    )
    group_first = torch.cumsum(group_size, 0) - group_size
    rank = torch.arange(key.shape[0], device=device) - group_first[group_of_pair]
    rows_per_group = torch.div(group_size + width - 1, width, rounding_mode="floor")
    row_first = torch.cumsum(rows_per_group, 0) - rows_per_group
    row_of_pair = row_first[group_of_pair] + torch.div(rank, width, rounding_mode="floor")
    table = torch.full((int(rows_per_group.sum()), width), -1, dtype=torch.long, device=device)
    table[row_of_pair, rank % width] = pair_segment
    row_group = torch.repeat_interleave(
        torch.arange(group_key.shape[0], device=device), rows_per_group
    )
    tile_index = group_key % tiles_per_image
    origin = torch.stack(
        [tile_index % columns, torch.div(tile_index, columns, rounding_mode="floor")], -1
    )
    stroke = torch.div(group_key, tiles_per_image, rounding_mode="floor")
    return Tiles(table, row_group, stroke, origin * tile, tile)
