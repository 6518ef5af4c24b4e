"""The builtin loss terms pass the loss contract (zero on a match, growing with the mismatch:
the contract's graded contexts reach every term, the consistency loss through the tracks)."""

from __future__ import annotations

import dataclasses
from typing import Any

from dmt_core.interfaces import LossContext
from dmt_core.testing import LossContract
from dmt_plugins.losses.priors import ExtentLoss
from dmt_plugins.losses.terms import ConsistencyLoss, GeometricLoss, SemanticLoss


class TestSemantic(LossContract):
    plugin = SemanticLoss
    distribution = "dmt-sketch"


class TestGeometric(LossContract):
    plugin = GeometricLoss
    distribution = "dmt-sketch"


class TestConsistency(LossContract):
    plugin = ConsistencyLoss
    distribution = "dmt-sketch"


class TestExtent(LossContract):
    """A prior: its mismatch is how far the strokes have shrunk towards their middles, from just
    over the shortest length (the kit's strokes scaled by 0.15: 4-5 px of 64) to a point."""

    plugin = ExtentLoss
    distribution = "dmt-sketch"

    def make_graded_context(
        self, mismatch: float, dtype: Any = None, device: Any = None
    ) -> LossContext:
        context = super().make_graded_context(mismatch, dtype, device)
        points = context.control_points.detach()
        middle = points.mean(dim=2, keepdim=True)
        shrunk = middle + 0.15 * (1 - mismatch) * (points - middle)
        return dataclasses.replace(context, control_points=shrunk.requires_grad_(True))

    def make_context(self) -> LossContext:
        # Strokes shrunk to a point have no direction to grow in: the checks use half-shrunk.
        return self.make_graded_context(0.5)


def test_extent_leaves_long_strokes_alone_and_lengthens_short_ones() -> None:
    import torch

    loss = ExtentLoss()
    canvas = torch.zeros(1, 3, 100, 100)
    line = torch.tensor([[[[0.0, 0], [1, 0], [2, 0], [3, 0]]]])  # 3 px, shortest is 5 px
    short = line.clone().requires_grad_(True)
    value = loss(LossContext(sketch=canvas, target=canvas, control_points=short))
    assert abs(value.item() - (1 - 3 / 5) ** 2) < 1e-5
    value.backward()
    assert short.grad[0, 0, 0, 0] > 0 > short.grad[0, 0, 3, 0], "the ends are not pushed apart"
    long = LossContext(sketch=canvas, target=canvas, control_points=line * 2)
    assert loss(long).item() == 0
