"""The basics of the trajectory math the core types rely on (the trajectory issue adds more)."""

from __future__ import annotations

import math

import pytest
import torch

from dmt_core.trajectory import bernstein, default_degree, evaluate, power


@pytest.mark.parametrize("n", [1, 5, 50, 200, 1000, 2000])
def test_bernstein_is_finite_and_a_partition_of_unity_in_float32(n: int) -> None:
    t = torch.linspace(0, 1, 401, dtype=torch.float32)
    values = bernstein(t, n)
    assert values.dtype == torch.float32 and values.shape == (401, n + 1)
    assert torch.isfinite(values).all()
    assert (values.sum(-1) - 1).abs().max() < 1e-5


def test_bernstein_matches_exact_reference() -> None:
    n = 40
    t = torch.linspace(0, 1, 33, dtype=torch.float64)
    exact = torch.tensor(
        [[math.comb(n, i) * x**i * (1 - x) ** (n - i) for i in range(n + 1)] for x in t.tolist()],
        dtype=torch.float64,
    )
    torch.testing.assert_close(bernstein(t, n), exact, atol=1e-12, rtol=0)
    assert bernstein(torch.tensor([0.0]), n)[0, 0] == 1
    assert bernstein(torch.tensor([1.0]), n)[0, -1] == 1


def test_evaluate_shapes_gradients_and_bases() -> None:
    coefficients = torch.randn(3, 4, 6, 2, requires_grad=True)
    t = torch.linspace(0, 1, 9)
    points = evaluate(coefficients, t)
    assert points.shape == (3, 4, 9, 2)
    points.sum().backward()
    assert coefficients.grad is not None and torch.isfinite(coefficients.grad).all()
    # The power basis at t = 0 picks the constant coefficient.
    torch.testing.assert_close(
        evaluate(coefficients, t, "power")[..., 0, :], coefficients[..., 0, :]
    )
    assert power(torch.tensor([2.0]), 3).tolist() == [[1, 2, 4, 8]]


def test_default_degree() -> None:
    assert default_degree(400) == 100 and default_degree(2) == 1
