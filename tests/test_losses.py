"""The builtin loss terms pass the loss contract, including their zero cases."""

from __future__ import annotations

import torch

from dmt_core.interfaces import LossContext
from dmt_core.testing import LossContract
from dmt_plugins.losses.terms import ConsistencyLoss, GeometricLoss, SemanticLoss


class TestSemantic(LossContract):
    plugin = SemanticLoss
    distribution = "dmt-sketch"

    def make_matching_context(self) -> LossContext:
        context = self.make_context()
        return LossContext(
            sketch=context.sketch,
            target=context.target,
            sketch_encoding=context.sketch_encoding,
            target_encoding=context.sketch_encoding,
        )


class TestGeometric(TestSemantic):
    plugin = GeometricLoss


def moving_strokes(shift: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Tracks on a 16 px grid moving right by 1 px a frame, and strokes moving by ``shift``."""
    frames = 5
    ys, xs = torch.meshgrid(torch.arange(0, 64, 16.0), torch.arange(0, 64, 16.0), indexing="ij")
    grid = torch.stack([xs.reshape(-1), ys.reshape(-1)], -1)
    positions = torch.stack([grid + torch.tensor([t, 0.0]) for t in range(frames)])  # (F, N, 2)
    base = torch.tensor(
        [[[10.0, 10], [20, 14], [30, 18], [40, 22]], [[12.0, 40], [20, 44], [28, 48], [36, 52]]]
    )
    coefficients = torch.stack(
        [base, base + torch.tensor([shift * (frames - 1), 0.0])], dim=2
    )  # linear in t
    return positions, coefficients.requires_grad_(True), torch.linspace(0, 1, frames)


class TestConsistency(LossContract):
    plugin = ConsistencyLoss
    distribution = "dmt-sketch"

    def _context(self, shift: float) -> LossContext:
        from dmt_core.trajectory import control_points

        positions, coefficients, times = moving_strokes(shift)
        frames = [0, 3]
        points = control_points(coefficients, times[frames]).detach().requires_grad_(True)
        sketch = torch.ones(2, 3, 64, 64, requires_grad=True)
        return LossContext(
            sketch=sketch,
            target=torch.ones(2, 3, 64, 64),
            control_points=points,
            times=times[frames],
            frame_indices=tuple(frames),
            frame_times=times,
            points_at=lambda t: control_points(coefficients, t),
            track_positions=positions,
            track_visible=torch.ones(positions.shape[:2], dtype=torch.bool),
        )

    def make_context(self) -> LossContext:
        return self._context(shift=3.0)  # strokes move 3x faster than the tracks

    def make_matching_context(self) -> LossContext:
        return self._context(shift=1.0)  # strokes move exactly with the tracks
