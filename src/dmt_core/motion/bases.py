"""Basis functions of time for motion trajectories: Bernstein, power, cubic B-spline, periodic.

Every function takes times ``t`` (any shape, values in [0, 1]) and a number of coefficients
``m = n + 1``, and returns the (..., m) basis values in ``t``'s dtype and device. The values are
constant data (no gradient flows to ``t``) and are computed in float64, where high degrees keep
their precision, then cast once.

- ``bernstein``: B_{n,i}(t) = C(n, i) t^i (1 - t)^(n - i), in log space so that n of several
  thousand stays finite (the direct formula overflows float32 from n = 132). Non-negative, sums
  to one: every coefficient moves the curve with the same total sensitivity at every t.
- ``power``: t^i, kept for the paper's ablation (its sensitivity grows from 1 at t = 0 to n + 1
  at t = 1).
- ``bspline``: a uniform, clamped cubic B-spline with m coefficients, i.e. a C2 chain of m - 3
  cubic Bernstein pieces. Also non-negative with unit sum, but each coefficient acts only on four
  neighbouring pieces, so long, complex motion stays well conditioned. With m <= 4 it is the
  Bernstein basis of degree m - 1.
- ``periodic``: a uniform periodic cubic B-spline with m coefficients (m pieces around a circle
  of period 1, coefficient i centred at t = i / m): every curve has the same value, velocity
  and acceleration at t = 0 as at t = 1, so an animation in it loops without a seam
  (:data:`LOOPING_BASES`). Non-negative, unit sum, local like ``bspline``.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, cast

if TYPE_CHECKING:
    import torch

BASES = ("bernstein", "power", "bspline", "periodic")
#: Bases whose curves return to their start at t = 1 with the same velocity: animations in them
#: loop (:attr:`dmt_core.data.animation.SketchAnimation.loops`).
LOOPING_BASES = ("periodic",)
SPLINE_DEGREE = 3


def constant_coefficients(basis: str, count: int) -> list[float]:
    """The ``count`` coefficients of the constant function 1 in ``basis``: moving every control
    point by a vector d adds d times these (all ones for the bases that sum to one; power: only
    the t^0 term)."""
    check_basis(basis)
    if basis == "power":
        return [1.0] + [0.0] * (count - 1)
    return [1.0] * count


def _as_float_tensor(t: torch.Tensor | float) -> torch.Tensor:
    import torch

    t = torch.as_tensor(t)
    return t if t.is_floating_point() else t.to(torch.get_default_dtype())


@functools.lru_cache(maxsize=64)
def _log_binomials(n: int) -> torch.Tensor:
    import torch

    i = torch.arange(n + 1, dtype=torch.float64)
    total = torch.lgamma(torch.tensor(n + 1.0, dtype=torch.float64))
    return total - torch.lgamma(i + 1) - torch.lgamma(n - i + 1)


def bernstein(t: torch.Tensor, n: int) -> torch.Tensor:
    """Bernstein basis of degree ``n``: (..., n + 1), exact 0 and 1 at t = 0 and t = 1."""
    import torch

    if n < 0:
        raise ValueError(f"degree must be >= 0, got {n}")
    t = _as_float_tensor(t)
    i = torch.arange(n + 1, dtype=torch.float64, device=t.device)
    tt = t.detach().to(torch.float64).unsqueeze(-1)
    # xlogy(0, 0) = 0, so t = 0 and t = 1 give exact zeros and ones.
    log_b = _log_binomials(n).to(t.device) + torch.xlogy(i, tt) + torch.xlogy(n - i, 1 - tt)
    return torch.exp(log_b).to(t.dtype)


def bernstein_derivative(t: torch.Tensor, n: int) -> torch.Tensor:
    """d/dt of the Bernstein basis: n (B_{n-1,i-1}(t) - B_{n-1,i}(t)), shape (..., n + 1)."""
    import torch

    t = _as_float_tensor(t)
    if n == 0:
        return torch.zeros((*t.shape, 1), dtype=t.dtype, device=t.device)
    lower = bernstein(t.detach().to(torch.float64), n - 1)
    pad = torch.zeros((*lower.shape[:-1], 1), dtype=lower.dtype, device=lower.device)
    derivative = n * (torch.cat([pad, lower], -1) - torch.cat([lower, pad], -1))
    return derivative.to(t.dtype)


def power(t: torch.Tensor, n: int) -> torch.Tensor:
    """Power basis t^i for i = 0..n: (..., n + 1)."""
    import torch

    t = _as_float_tensor(t)
    i = torch.arange(n + 1, dtype=torch.float64, device=t.device)
    return torch.pow(t.detach().to(torch.float64).unsqueeze(-1), i).to(t.dtype)


def power_derivative(t: torch.Tensor, n: int) -> torch.Tensor:
    """d/dt of the power basis: i t^(i - 1), shape (..., n + 1)."""
    import torch

    t = _as_float_tensor(t)
    i = torch.arange(n + 1, dtype=torch.float64, device=t.device)
    tt = t.detach().to(torch.float64).unsqueeze(-1)
    return (i * torch.pow(tt, (i - 1).clamp(min=0))).to(t.dtype)


def spline_knots(count: int, device: torch.device | None = None) -> torch.Tensor:
    """The clamped uniform knot vector of a cubic B-spline with ``count`` coefficients (>= 4)."""
    import torch

    pieces = count - SPLINE_DEGREE
    inner = torch.linspace(0, 1, pieces + 1, dtype=torch.float64, device=device)
    ends = torch.ones(SPLINE_DEGREE, dtype=torch.float64, device=device)
    return torch.cat([0 * ends, inner, ends])


def _spline_bases(t: torch.Tensor, count: int) -> list[torch.Tensor]:
    """Cox-de Boor: the B-spline bases of degree 0..3 on the clamped knots, float64."""
    import torch

    knots = spline_knots(count, t.device)
    tt = t.to(torch.float64).clamp(0, 1).unsqueeze(-1)
    left, right = knots[:-1], knots[1:]
    # Degree 0: the half-open span [u_i, u_{i+1}); t = 1 belongs to the last non-empty span.
    last = count - 1
    spans = (tt >= left) & (tt < right)
    spans[..., last] |= tt[..., 0] >= 1
    levels = [spans.to(torch.float64)]
    for degree in range(1, SPLINE_DEGREE + 1):
        previous = levels[-1]
        width = previous.shape[-1] - 1
        u0, u1 = knots[:width], knots[degree : degree + width]
        v0, v1 = knots[1 : 1 + width], knots[degree + 1 : degree + 1 + width]
        a = _safe_divide(tt - u0, u1 - u0) * previous[..., :width]
        b = _safe_divide(v1 - tt, v1 - v0) * previous[..., 1 : width + 1]
        levels.append(a + b)
    return levels


def _safe_divide(numerator: torch.Tensor, denominator: torch.Tensor) -> torch.Tensor:
    import torch

    # Zero-width knot spans contribute nothing (the 0/0 = 0 convention of Cox-de Boor).
    safe = torch.where(denominator > 0, denominator, torch.ones_like(denominator))
    return torch.where(denominator > 0, numerator / safe, torch.zeros_like(numerator))


def bspline(t: torch.Tensor, count: int) -> torch.Tensor:
    """Clamped uniform cubic B-spline basis with ``count`` coefficients: (..., count)."""
    t = _as_float_tensor(t)
    if count <= SPLINE_DEGREE + 1:
        return bernstein(t, count - 1)
    return _spline_bases(t.detach(), count)[-1].to(t.dtype)


def bspline_derivative(t: torch.Tensor, count: int) -> torch.Tensor:
    """d/dt of the cubic B-spline basis, (..., count)."""
    import torch

    t = _as_float_tensor(t)
    if count <= SPLINE_DEGREE + 1:
        return bernstein_derivative(t, count - 1)
    quadratic = _spline_bases(t.detach(), count)[-2]  # (..., count + 1)
    knots = spline_knots(count, t.device)
    p = SPLINE_DEGREE
    i = torch.arange(count, device=t.device)
    first = _safe_divide(p * quadratic[..., :count], knots[i + p] - knots[i])
    second = _safe_divide(p * quadratic[..., 1 : count + 1], knots[i + p + 1] - knots[i + 1])
    return (first - second).to(t.dtype)


def _cardinal_spline(x: torch.Tensor, derivative: bool) -> torch.Tensor:
    """The uniform cubic B-spline centred at 0 (support [-2, 2]), or its derivative, float64."""
    import torch

    a = x.abs()
    if derivative:
        inner = -2 * x + 1.5 * x * a
        outer = -torch.sign(x) * (2 - a) ** 2 / 2
    else:
        inner = (4 - 6 * a**2 + 3 * a**3) / 6
        outer = (2 - a) ** 3 / 6
    return torch.where(a < 1, inner, torch.where(a < 2, outer, torch.zeros_like(x)))


def periodic(t: torch.Tensor, count: int, derivative: bool = False) -> torch.Tensor:
    """Periodic uniform cubic B-spline basis with ``count`` coefficients: (..., count); with
    ``derivative``, d/dt of it."""
    import torch

    t = _as_float_tensor(t)
    tt = t.detach().to(torch.float64).unsqueeze(-1) * count
    i = torch.arange(count, dtype=torch.float64, device=t.device)
    # Each basis function is the cardinal spline wrapped around the circle; its support of 4
    # pieces covers the circle more than once when count < 4, so sum the wraps that reach t.
    wraps = range(-(4 // count) - 1, 4 // count + 2)
    # sum() starts at the int 0: mypy cannot see the tensor it gives here.
    values = cast(
        "torch.Tensor", sum(_cardinal_spline(tt - i - k * count, derivative) for k in wraps)
    )
    scale = count if derivative else 1
    return (scale * values).to(t.dtype)


def check_basis(basis: str) -> str:
    """Return ``basis`` if dmt knows it, else raise a :class:`DmtError` listing the known ones."""
    from dmt_core.errors import DmtError

    if basis not in BASES:
        raise DmtError(f"unknown trajectory basis {basis!r}; known: {', '.join(BASES)}")
    return basis


def basis_matrix(
    t: torch.Tensor, count: int, basis: str = "bernstein", derivative: bool = False
) -> torch.Tensor:
    """The (..., count) values (or time derivatives) of ``count`` basis functions at ``t``."""
    check_basis(basis)
    if count < 1:
        raise ValueError(f"need at least one coefficient, got {count}")
    if basis == "bernstein":
        return (bernstein_derivative if derivative else bernstein)(t, count - 1)
    if basis == "power":
        return (power_derivative if derivative else power)(t, count - 1)
    if basis == "periodic":
        return periodic(t, count, derivative)
    return (bspline_derivative if derivative else bspline)(t, count)
