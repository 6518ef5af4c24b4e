"""Trajectory bases, evaluation and fitting: properties, stability and fitting behaviour."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from dmt_core import DmtError, ShapeError, SketchAnimation
from dmt_core.motion.bases import basis_matrix, bspline, power, spline_knots
from dmt_core.motion.trajectory import (
    bernstein,
    control_points,
    default_degree,
    elevate_degree,
    evaluate,
    fit,
    spline_degree_for_spacing,
    velocity,
)

BASES = ("bernstein", "power", "bspline")
times = st.lists(st.floats(0, 1), min_size=1, max_size=20)


@settings(max_examples=60, deadline=None)
@given(count=st.integers(1, 300), t=times, basis=st.sampled_from(["bernstein", "bspline"]))
def test_partition_of_unity_and_non_negative(count: int, t: list[float], basis: str) -> None:
    values = basis_matrix(torch.tensor(t, dtype=torch.float32), count, basis)
    assert values.shape == (len(t), count)
    assert torch.isfinite(values).all() and (values >= 0).all()
    assert (values.sum(-1) - 1).abs().max() < 1e-5


@settings(max_examples=40, deadline=None)
@given(
    count=st.integers(1, 80),
    basis=st.sampled_from(["bernstein", "bspline"]),
    seed=st.integers(0, 99),
)
def test_endpoints_interpolate_first_and_last_coefficient(
    count: int, basis: str, seed: int
) -> None:
    coefficients = torch.randn(3, count, 2, generator=torch.Generator().manual_seed(seed))
    ends = evaluate(coefficients, torch.tensor([0.0, 1.0]), basis)
    torch.testing.assert_close(ends[:, 0], coefficients[:, 0], atol=1e-5, rtol=0)
    torch.testing.assert_close(ends[:, 1], coefficients[:, -1], atol=1e-5, rtol=0)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(0, 60), times_up=st.integers(1, 5), seed=st.integers(0, 99))
def test_degree_elevation_leaves_the_curve_unchanged(n: int, times_up: int, seed: int) -> None:
    generator = torch.Generator().manual_seed(seed)
    coefficients = 100 * torch.randn(2, n + 1, 2, generator=generator, dtype=torch.float64)
    raised = elevate_degree(coefficients, times_up)
    assert raised.shape == (2, n + 1 + times_up, 2)
    t = torch.linspace(0, 1, 57, dtype=torch.float64)
    torch.testing.assert_close(evaluate(raised, t), evaluate(coefficients, t), atol=1e-9, rtol=0)


@settings(max_examples=40, deadline=None)
@given(
    data_degree=st.integers(0, 6),
    extra=st.integers(0, 10),
    method=st.sampled_from(["interp", "lstsq", "default"]),
    basis=st.sampled_from(BASES),
    seed=st.integers(0, 99),
)
def test_fits_are_exact_for_lower_degree_polynomials(
    data_degree: int, extra: int, method: str, basis: str, seed: int
) -> None:
    if basis == "bspline":
        data_degree = min(data_degree, 3)  # cubic splines hold cubics exactly, not more
    degree = max(data_degree + extra, 3 if basis == "bspline" else 0)
    generator = torch.Generator().manual_seed(seed)
    t = torch.linspace(0, 1, 2 * degree + 5, dtype=torch.float64)
    powers = torch.stack([t**k for k in range(data_degree + 1)], dim=-1)
    truth = powers @ (
        50 * torch.randn(data_degree + 1, 2, generator=generator, dtype=torch.float64)
    )
    coefficients = fit(t, truth, degree, method=method, basis=basis)
    assert coefficients.shape == (degree + 1, 2)
    # The smoothing default is exact up to its weakest penalty (relative 1e-8, chosen by GCV).
    relative = 1e-5 if method == "default" else 1e-6
    tolerance = relative * max(1.0, float(truth.abs().max()))
    assert (evaluate(coefficients, t, basis) - truth).abs().max() < tolerance


@pytest.mark.parametrize("n", [50, 200, 1000, 2000])
def test_bernstein_float32_is_stable_and_matches_a_float64_reference(n: int) -> None:
    t = torch.linspace(0, 1, 401, dtype=torch.float32)
    values = bernstein(t, n)
    assert torch.isfinite(values).all()
    assert (values.sum(-1) - 1).abs().max() < 1e-5
    # Independent reference: Python floats, lgamma per term.
    picks = [0, 37, 200, 333, 400]
    for row in picks:
        x = float(t[row])
        for i in range(0, n + 1, max(1, n // 50)):
            log_c = math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1)
            if x in (0.0, 1.0):
                exact = float((x == 0.0 and i == 0) or (x == 1.0 and i == n))
            else:
                exact = math.exp(log_c + i * math.log(x) + (n - i) * math.log1p(-x))
            assert abs(float(values[row, i]) - exact) < 1e-5


def test_bernstein_matches_exact_binomials() -> None:
    n = 40
    t = torch.linspace(0, 1, 33, dtype=torch.float64)
    exact = torch.tensor(
        [[math.comb(n, i) * x**i * (1 - x) ** (n - i) for i in range(n + 1)] for x in t.tolist()],
        dtype=torch.float64,
    )
    torch.testing.assert_close(bernstein(t, n), exact, atol=1e-12, rtol=0)


def test_small_bsplines_are_bernstein() -> None:
    t = torch.linspace(0, 1, 9, dtype=torch.float64)
    for count in (1, 2, 3, 4):
        torch.testing.assert_close(bspline(t, count), bernstein(t, count - 1))


@pytest.mark.parametrize("basis", BASES)
def test_velocity_is_the_time_derivative(basis: str) -> None:
    coefficients = torch.randn(
        3, 9, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(1)
    )
    t = torch.tensor([0.0, 0.1, 0.45, 0.8, 1.0], dtype=torch.float64)
    h = 1e-6
    inner = t.clamp(h, 1 - h)
    numeric = (
        evaluate(coefficients, inner + h, basis) - evaluate(coefficients, inner - h, basis)
    ) / (2 * h)
    torch.testing.assert_close(velocity(coefficients, inner, basis), numeric, atol=1e-5, rtol=1e-6)


def test_evaluation_shapes_gradients_and_errors() -> None:
    coefficients = torch.randn(5, 4, 11, 2, requires_grad=True)
    t = torch.linspace(0, 1, 7)
    points = control_points(coefficients, t)
    assert points.shape == (7, 5, 4, 2)
    points.square().sum().backward()
    assert coefficients.grad is not None and torch.isfinite(coefficients.grad).all()
    assert power(torch.tensor([2.0]), 3).tolist() == [[1, 2, 4, 8]]
    with pytest.raises(ShapeError, match=r"expected shape \(\*, n\+1, 2\)"):
        evaluate(torch.zeros(3, 4, 3), t)
    with pytest.raises(DmtError, match="unknown trajectory basis 'chebyshev'"):
        evaluate(coefficients, t, "chebyshev")


def test_fit_ignores_invisible_samples_and_batches_patterns() -> None:
    t = torch.linspace(0, 1, 40, dtype=torch.float64)
    truth = torch.stack([10 + 30 * t, 5 - 20 * t**2], -1).expand(6, 40, 2).clone()
    weights = torch.ones(6, 40)
    weights[1, 10:20] = 0
    weights[2, :25] = 0
    truth[1, 10:20] = float("nan")  # lost track: whatever is stored there must not matter
    truth[2, :25] = 1e6
    for method in ("default", "lstsq", "ridge", "interp"):
        coefficients = fit(t, truth, 8, weights=weights, method=method)
        assert coefficients.shape == (6, 9, 2) and torch.isfinite(coefficients).all()
        single = fit(t[25:], truth[2, 25:], 8, method=method)
        torch.testing.assert_close(
            evaluate(coefficients[2], t[25:]), evaluate(single, t[25:]), atol=1e-6, rtol=0
        )
    with pytest.raises(DmtError, match="1 of 2 trajectories have no sample"):
        fit(t, truth[:2], 4, weights=torch.stack([torch.ones(40), torch.zeros(40)]))
    with pytest.raises(ShapeError):
        fit(t, truth[:, :30], 4)
    with pytest.raises(DmtError, match="unknown fitting method"):
        fit(t, truth, 4, method="spline")


def test_default_fit_denoises_where_least_squares_chases_noise() -> None:
    generator = torch.Generator().manual_seed(0)
    t = torch.linspace(0, 1, 200, dtype=torch.float64)
    truth = torch.stack([200 + 80 * torch.sin(6 * t), 150 + 60 * torch.cos(4 * t)], -1)
    noisy = truth + torch.randn(50, 200, 2, generator=generator, dtype=torch.float64)
    errors = {}
    for method in ("default", "lstsq"):
        coefficients = fit(t, noisy, 99, method=method)
        errors[method] = float((evaluate(coefficients, t) - truth).abs().mean())
    assert errors["default"] < 0.5 * errors["lstsq"], errors


def test_results_keep_dtype_and_device() -> None:
    t = torch.linspace(0, 1, 30)
    samples = torch.rand(4, 30, 2) * 100
    coefficients = fit(t, samples, 7, basis="bspline")
    assert coefficients.dtype == torch.float32 and coefficients.device == samples.device


def test_animation_plays_any_basis() -> None:
    t = torch.linspace(0, 1, 25, dtype=torch.float64)
    path = torch.stack([10 + 100 * t, 20 + 50 * t * t], -1)
    for basis in BASES:
        coefficients = fit(t, path.expand(2, 4, 25, 2), 6, basis=basis)
        animation = SketchAnimation(
            coefficients.numpy(), np.ones((1, 2)), (128, 128), 1.0, 24, basis
        )
        points = animation.control_points(np.array([0.0, 0.5, 1.0]))
        np.testing.assert_allclose(points[:, 0, 0], path[[0, 12, 24]].numpy(), atol=1e-4)


def test_default_degree_and_knot_spacing() -> None:
    assert default_degree(400) == 100 and default_degree(2) == 1
    degree = spline_degree_for_spacing(400, 2)
    assert degree == 202  # 200 cubic pieces of 2 frames need 203 coefficients
    knots = spline_knots(degree + 1)
    assert float(knots[4] - knots[3]) * 399 == pytest.approx(399 / 200)
    with pytest.raises(ValueError):
        spline_degree_for_spacing(10, 0)
