"""The cubic Bezier weights every stroke is sampled with (dmt_core.motion.bezier)."""

from __future__ import annotations

import numpy as np
import torch

from dmt_core.motion.bezier import cubic_weights


def test_the_weights_sum_to_one_and_hit_the_end_points() -> None:
    u = np.linspace(0, 1, 9)
    weights = cubic_weights(u)
    assert weights.shape == (9, 4)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0)
    np.testing.assert_allclose(weights[0], [1, 0, 0, 0])
    np.testing.assert_allclose(weights[-1], [0, 0, 0, 1])


def test_a_cubic_with_evenly_spaced_control_points_is_the_straight_line() -> None:
    """Control values 0, 1/3, 2/3, 1 make the cubic the identity: x(u) = u."""
    u = np.linspace(0, 1, 7)
    np.testing.assert_allclose(cubic_weights(u) @ np.array([0, 1 / 3, 2 / 3, 1]), u)


def test_torch_in_torch_out_with_gradients() -> None:
    u = torch.linspace(0, 1, 5, requires_grad=True)
    weights = cubic_weights(u)
    assert isinstance(weights, torch.Tensor) and weights.shape == (5, 4)
    np.testing.assert_allclose(
        weights.detach().numpy(), cubic_weights(np.linspace(0, 1, 5)), atol=1e-6
    )
    (weights[:, 1] * torch.arange(5.0)).sum().backward()
    assert u.grad is not None and torch.isfinite(u.grad).all()
