"""The paper's three loss terms (section 4.3)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from dmt_core.errors import DmtError
from dmt_core.interfaces import BaseLoss, LossContext
from dmt_core.options import option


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
        return sum(
            (a - b.detach()).square().mean()
            for a, b in zip(sketch.layers, target.layers, strict=True)
        )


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

    Needs ``context.extras``: ``"points_at"`` (times (T,) -> (T, S, P, 2) control points,
    differentiable), ``"track_positions"`` (F, N, 2) and ``"track_visible"`` (F, N) tensors on the
    canvas, ``"frame_times"`` (F,) and ``"frame_indices"`` (B,) of the batch.
    """

    name: ClassVar[str] = "consistency"
    summary: ClassVar[str] = "stroke points move with the sparse tracks over time (paper L_cons)"
    Options: ClassVar[type] = ConsistencyOptions

    def __call__(self, context: LossContext) -> torch.Tensor:
        extras = context.extras
        needed = ("points_at", "track_positions", "track_visible", "frame_times", "frame_indices")
        if context.control_points is None or any(k not in extras for k in needed):
            raise DmtError(
                f"the consistency loss needs control points and extras {', '.join(needed)}"
            )
        positions, visible = extras["track_positions"], extras["track_visible"]
        frames = positions.shape[0]
        scale = float(context.sketch.shape[-1])
        generator = torch.Generator().manual_seed(
            self.options.seed + int(extras["frame_indices"][0])
        )
        u = torch.linspace(
            0, 1, self.options.points, dtype=context.control_points.dtype, device=positions.device
        )
        total = context.control_points.sum() * 0
        count = 0
        for row, frame in enumerate(extras["frame_indices"]):
            here = visible[frame]
            if not bool(here.any()):
                continue
            points = _bezier(context.control_points[row], u)  # (S, U, 2)
            flat = points.reshape(-1, 2)
            anchors = positions[frame][here]  # (M, 2)
            nearest = torch.cdist(flat.detach(), anchors).argmin(dim=1)
            track_ids = torch.nonzero(here).squeeze(-1)[nearest]  # (S * U,)
            others = torch.randint(0, frames, (self.options.times,), generator=generator).to(
                positions.device
            )
            later = extras["points_at"](extras["frame_times"][others])  # (k, S, P, 2)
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
    c = control[:, :4]
    w = torch.stack([(1 - u) ** 3, 3 * u * (1 - u) ** 2, 3 * u**2 * (1 - u), u**3], dim=-1)
    return torch.einsum("uk,skc->suc", w, c)
