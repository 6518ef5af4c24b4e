"""The builtin loss terms pass the loss contract (zero on a match, growing with the mismatch:
the contract's graded contexts reach every term, the consistency loss through the tracks)."""

from __future__ import annotations

from dmt_core.testing import LossContract
from dmt_plugins.losses.terms import ConsistencyLoss, GeometricLoss, OutsideLoss, SemanticLoss


class TestSemantic(LossContract):
    plugin = SemanticLoss
    distribution = "dmt-sketch"


class TestGeometric(LossContract):
    plugin = GeometricLoss
    distribution = "dmt-sketch"


class TestConsistency(LossContract):
    plugin = ConsistencyLoss
    distribution = "dmt-sketch"


class TestOutside(LossContract):
    plugin = OutsideLoss
    distribution = "dmt-sketch"


def test_outside_pulls_a_stroke_back_onto_the_mask() -> None:
    """A straight stroke lying right of a square mask: the loss is its mean distance from the
    square in canvas widths, and one gradient step moves every point left, towards it."""
    import numpy as np
    import torch

    from dmt_core.pipeline.initialisation.drawing import distance_outside
    from dmt_core.plugin.interfaces import LossContext

    mask = np.zeros((1, 32, 32), bool)
    mask[0, 8:24, 8:16] = True  # columns 8..15
    x = 25.0  # 10 px right of the mask's last column
    control = torch.tensor([[[[x, 10.0], [x, 14], [x, 18], [x, 22]]]], requires_grad=True)
    context = LossContext(
        sketch=torch.zeros(1, 3, 32, 32),
        target=torch.zeros(1, 3, 32, 32),
        control_points=control,
        outside_distance=torch.from_numpy(np.stack([distance_outside(m) for m in mask])),
    )
    value = OutsideLoss()(context)
    assert abs(float(value.detach()) - 10 / 32) < 0.2 / 32  # DIST_L2's 5x5 mask is within 0.1 px
    value.backward()
    assert control.grad is not None
    assert (control.grad[..., 0] > 0).all() and control.grad[..., 1].abs().max() < 1e-6


def test_outside_says_what_it_needs() -> None:
    import pytest
    import torch

    from dmt_core.errors import DmtError
    from dmt_core.plugin.interfaces import LossContext

    context = LossContext(sketch=torch.zeros(1, 3, 8, 8), target=torch.zeros(1, 3, 8, 8))
    with pytest.raises(DmtError, match="outside_distance"):
        OutsideLoss()(context)
