"""The paper's three loss terms (section 4.3) and the mask's own (issue 53)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, cast

import torch

from dmt_core.errors import DmtError
from dmt_core.motion.bezier import cubic_weights
from dmt_core.plugin.interfaces import BaseLoss, LossContext
from dmt_core.plugin.options import option


def _encodings(context: LossContext):
    if context.sketch_encoding is None or context.target_encoding is None:
        raise DmtError("this loss needs an encoder's view of the sketch and of the frames")
    return context.sketch_encoding, context.target_encoding


class SemanticLoss(BaseLoss):
    """Mean over the batch of 1 - cos(embedding(sketch), embedding(frame))."""

    name: ClassVar[str] = "semantic"
    summary: ClassVar[str] = "cosine distance of sketch and frame embeddings (paper L_sem)"

    def __call__(self, context: LossContext) -> torch.Tensor:
        sketch, target = _encodings(context)
        cosine = torch.nn.functional.cosine_similarity(
            sketch.embedding, target.embedding.detach(), dim=-1
        )
        return (1 - cosine).mean()


class GeometricLoss(BaseLoss):
    """Sum over the encoder's layers of the mean squared difference of the feature maps."""

    name: ClassVar[str] = "geometric"
    summary: ClassVar[str] = "L2 distance of sketch and frame intermediate features (paper L_geo)"

    def __call__(self, context: LossContext) -> torch.Tensor:
        sketch, target = _encodings(context)
        if not sketch.layers:
            return sketch.embedding.sum() * 0
        # sum() starts at the int 0, so mypy cannot see a tensor; summed in order, as before.
        layers = zip(sketch.layers, target.layers, strict=True)
        return cast(torch.Tensor, sum((a - b.detach()).square().mean() for a, b in layers))


@dataclass(frozen=True)
class ConsistencyOptions:
    points: int = option(8, "points sampled along each stroke (N_p)", minimum=1)
    times: int = option(4, "other frames t sampled per frame i", minimum=1)
    seed: int = option(0, "seed of the frame sampling")


class ConsistencyLoss(BaseLoss):
    """The paper's L_cons: a point p on stroke j at frame i should move like its nearest visible
    tracked point N(p, i): T(p, i, t) = p - N(p, i) + track(N(p, i), t). The loss is the mean
    squared distance, in canvas widths, between T and the stroke's own point at frame t, over
    sampled t where that track is visible.

    Needs the context's ``control_points``, ``points_at``, ``track_positions``,
    ``track_visible``, ``frame_times`` and ``frame_indices`` (see :class:`LossContext`).
    """

    name: ClassVar[str] = "consistency"
    summary: ClassVar[str] = "stroke points move with the sparse tracks over time (paper L_cons)"
    Options: ClassVar[type] = ConsistencyOptions

    def __call__(self, context: LossContext) -> torch.Tensor:
        needed = (
            "control_points",
            "points_at",
            "track_positions",
            "track_visible",
            "frame_times",
            "frame_indices",
        )
        missing = [k for k in needed if getattr(context, k) is None]
        if missing:
            raise DmtError(f"the consistency loss needs the context's {', '.join(missing)}")
        positions, visible = context.track_positions, context.track_visible
        points_at, frame_times = context.points_at, context.frame_times
        indices, control_points = context.frame_indices, context.control_points
        assert positions is not None and visible is not None and indices is not None
        assert control_points is not None
        assert points_at is not None and frame_times is not None
        frames = positions.shape[0]
        scale = float(context.sketch.shape[-1])
        generator = torch.Generator().manual_seed(self.options.seed + int(indices[0]))
        u = torch.linspace(
            0, 1, self.options.points, dtype=control_points.dtype, device=positions.device
        )
        total = control_points.sum() * 0
        count = 0
        for row, frame in enumerate(indices):
            here = visible[frame]
            if not bool(here.any()):
                continue
            points = _bezier(control_points[row], u)  # (S, U, 2)
            flat = points.reshape(-1, 2)
            anchors = positions[frame][here]  # (M, 2)
            # Differences, not the matrix-product expansion, whose rounding (and so the
            # nearest track at a near tie) depends on the batch's shape and the CPU.
            exact = "donot_use_mm_for_euclid_dist"
            nearest = torch.cdist(flat.detach(), anchors, compute_mode=exact).argmin(dim=1)
            track_ids = torch.nonzero(here).squeeze(-1)[nearest]  # (S * U,)
            others = torch.randint(0, frames, (self.options.times,), generator=generator).to(
                positions.device
            )
            later = points_at(frame_times[others])  # (k, S, P, 2)
            for k, other in enumerate(others):
                seen = visible[other, track_ids]
                if not bool(seen.any()):
                    continue
                moved = flat - positions[frame, track_ids] + positions[other, track_ids]
                own = _bezier(later[k], u).reshape(-1, 2)
                error = ((moved - own) / scale).square().sum(-1)
                total = total + error[seen].sum()
                count += int(seen.sum())
        return total / max(1, count)


def _bezier(control: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Points at parameters u (U,) along each stroke's first cubic: (S, 4+, 2) -> (S, U, 2)."""
    return torch.einsum("uk,skc->suc", cubic_weights(u), control[:, :4])


@dataclass(frozen=True)
class OutsideOptions:
    samples: int = option(16, "points sampled along each cubic of a stroke", minimum=2)


class OutsideLoss(BaseLoss):
    """Ink beyond the object's mask, by how far: the mean over points sampled along every
    stroke of their distance outside their frame's mask, in canvas widths (0 on the mask).
    Its gradient points each such point straight back to the mask, so where a stroke follows
    a track off the object (or its trajectory cannot bend as fast as the object), the mask
    wins.

    Needs the context's ``control_points`` and ``outside_distance`` (see
    :class:`LossContext`); points beyond the canvas count as far as its edge.
    """

    name: ClassVar[str] = "outside"
    summary: ClassVar[str] = "stroke points outside the frame's object mask, by their distance"
    Options: ClassVar[type] = OutsideOptions

    def __call__(self, context: LossContext) -> torch.Tensor:
        distance, control = context.outside_distance, context.control_points
        if distance is None or control is None:
            raise DmtError("the outside loss needs the context's outside_distance (masks)")
        batch, height, width = distance.shape
        u = torch.linspace(0, 1, self.options.samples, dtype=control.dtype, device=control.device)
        weights = cubic_weights(u)  # (U, 4)
        cubics = [control[:, :, i : i + 4] for i in range(0, control.shape[2] - 1, 3)]
        points = torch.cat([torch.einsum("uk,bskc->bsuc", weights, c) for c in cubics], 2)
        # grid_sample's align_corners=True puts -1 and 1 on the first and last pixel centres,
        # the canvas's integer coordinates.
        scale = torch.tensor([width - 1, height - 1], dtype=points.dtype, device=points.device)
        grid = (points / scale * 2 - 1).reshape(batch, 1, -1, 2)
        sampled = torch.nn.functional.grid_sample(
            distance[:, None].to(points.dtype),
            grid,
            mode="bilinear",
            padding_mode="border",
            align_corners=True,
        )
        return sampled.mean() / max(height, width)
