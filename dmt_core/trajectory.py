"""Differentiable Motion Trajectories: polynomial paths in normalised time t in [0, 1].

Each control point of each stroke follows ``P(t) = sum_i B_i(t) k_i`` with coefficients
``k_i`` in pixels. The default basis is Bernstein's, evaluated in log space so that degrees of
several hundred stay finite in float32 (the direct formula overflows from n = 132); the power
basis ``t**i`` is kept for the paper's ablation.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

from dmt_core.errors import DmtError, ShapeError

if TYPE_CHECKING:
    import torch

BASES = ("bernstein", "power")


def check_basis(basis: str) -> str:
    """Return ``basis`` if dmt knows it, else raise a :class:`DmtError` listing the known ones."""
    if basis not in BASES:
        raise DmtError(f"unknown trajectory basis {basis!r}; known: {', '.join(BASES)}")
    return basis


@functools.lru_cache(maxsize=64)
def _log_binomials(n: int) -> torch.Tensor:
    import torch

    # float64 lgamma: float32 cancellation in lgamma(n + 1) - lgamma(i + 1) - ... costs ~1e-4
    # at n = 1000, well above the accuracy the basis needs.
    i = torch.arange(n + 1, dtype=torch.float64)
    return (
        torch.lgamma(torch.tensor(n + 1.0, dtype=torch.float64))
        - torch.lgamma(i + 1)
        - torch.lgamma(n - i + 1)
    )


def bernstein(t: torch.Tensor, n: int) -> torch.Tensor:
    """Bernstein basis ``B_{n,i}(t) = C(n, i) t^i (1 - t)^(n - i)`` for i = 0..n.

    Args:
        t: times in [0, 1], any shape (...), floating.
        n: the degree (>= 0).

    Returns:
        (..., n + 1) basis values in ``t``'s dtype and device; exact zeros and ones at t = 0 and
        t = 1, and rows summing to one.
    """
    import torch

    if n < 0:
        raise ValueError(f"degree must be >= 0, got {n}")
    t = torch.as_tensor(t)
    if not t.is_floating_point():
        t = t.to(torch.get_default_dtype())
    # The basis is constant data (no gradient flows to t), so it is computed in float64, where
    # i * log(t) keeps its precision at high degree, and cast once at the end.
    i = torch.arange(n + 1, dtype=torch.float64, device=t.device)
    log_c = _log_binomials(n).to(device=t.device)
    tt = t.detach().to(torch.float64).unsqueeze(-1)
    log_b = log_c + torch.xlogy(i, tt) + torch.xlogy(n - i, 1 - tt)
    return torch.exp(log_b).to(t.dtype)


def power(t: torch.Tensor, n: int) -> torch.Tensor:
    """Power basis ``t^i`` for i = 0..n: (..., n + 1), the paper's ablation baseline."""
    import torch

    t = torch.as_tensor(t)
    if not t.is_floating_point():
        t = t.to(torch.get_default_dtype())
    i = torch.arange(n + 1, dtype=t.dtype, device=t.device)
    return torch.pow(t.unsqueeze(-1), i)


def basis_matrix(t: torch.Tensor, n: int, basis: str = "bernstein") -> torch.Tensor:
    """The (T, n + 1) matrix of basis functions at times ``t`` (T,)."""
    functions = {"bernstein": bernstein, "power": power}
    return functions[check_basis(basis)](t, n)


def evaluate(coefficients: torch.Tensor, t: torch.Tensor, basis: str = "bernstein") -> torch.Tensor:
    """Evaluate trajectories at times ``t``.

    Args:
        coefficients: (..., n + 1, 2) coefficients per trajectory.
        t: (T,) times in [0, 1].
        basis: ``"bernstein"`` or ``"power"``.

    Returns:
        (..., T, 2) positions; differentiable with respect to ``coefficients``.
    """
    import torch

    if coefficients.ndim < 2 or coefficients.shape[-1] != 2:
        raise ShapeError("coefficients", ("*", "n+1", 2), tuple(coefficients.shape))
    t = torch.as_tensor(t, device=coefficients.device)
    if t.ndim != 1:
        raise ShapeError("t", ("T",), tuple(t.shape))
    degree = coefficients.shape[-2] - 1
    matrix = basis_matrix(t.to(coefficients.dtype), degree, basis)
    return torch.einsum("ti,...ic->...tc", matrix, coefficients)


def default_degree(num_frames: int) -> int:
    """The paper's default degree for a clip of ``num_frames`` frames: N_f / 4 (at least 1)."""
    return max(1, math.floor(num_frames / 4))
