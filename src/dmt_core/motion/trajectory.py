"""Differentiable Motion Trajectories: control points that move along polynomial paths.

Each control point of each stroke follows ``P(t) = sum_i B_i(t) q_i`` over normalised time
t in [0, 1], with coefficients ``q_i`` in pixels and a basis from :mod:`dmt_core.motion.bases`
(Bernstein by default, as in the paper). Coefficients are the optimised parameters; the
evaluation below is differentiable with respect to them and runs on their device and dtype.

Public names: :func:`bernstein`, :func:`evaluate`, :func:`velocity`, :func:`control_points`,
:func:`fit` (from :mod:`dmt_core.motion.fitting`), :func:`elevate_degree`, :func:`default_degree`,
:func:`spline_degree_for_spacing`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from dmt_core.errors import ShapeError
from dmt_core.motion.bases import BASES, basis_matrix, bernstein, check_basis
from dmt_core.motion.fitting import fit

if TYPE_CHECKING:
    import torch

__all__ = [
    "BASES",
    "basis_matrix",
    "bernstein",
    "check_basis",
    "control_points",
    "default_degree",
    "elevate_degree",
    "evaluate",
    "fit",
    "spline_degree_for_spacing",
    "velocity",
]


def _check(coefficients: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    import torch

    if coefficients.ndim < 2 or coefficients.shape[-1] != 2:
        raise ShapeError("coefficients", ("*", "n+1", 2), tuple(coefficients.shape))
    t = torch.as_tensor(t, device=coefficients.device)
    if t.ndim != 1:
        raise ShapeError("t", ("T",), tuple(t.shape))
    return t.to(coefficients.dtype)


def evaluate(coefficients: torch.Tensor, t: torch.Tensor, basis: str = "bernstein") -> torch.Tensor:
    """Positions along trajectories.

    Args:
        coefficients: (..., n + 1, 2) coefficients of each trajectory, pixels.
        t: (T,) normalised times in [0, 1].
        basis: ``"bernstein"``, ``"power"`` or ``"bspline"``.

    Returns:
        (..., T, 2) positions, differentiable with respect to ``coefficients``.
    """
    import torch

    t = _check(coefficients, t)
    matrix = basis_matrix(t, coefficients.shape[-2], basis)
    return torch.einsum("ti,...ic->...tc", matrix, coefficients)


def velocity(coefficients: torch.Tensor, t: torch.Tensor, basis: str = "bernstein") -> torch.Tensor:
    """Time derivatives dP/dt along trajectories, (..., T, 2), in pixels per unit of t.

    Divide by the clip's duration in frames, ``N_f - 1``, for pixels per frame.
    """
    import torch

    t = _check(coefficients, t)
    matrix = basis_matrix(t, coefficients.shape[-2], basis, derivative=True)
    return torch.einsum("ti,...ic->...tc", matrix, coefficients)


def control_points(
    coefficients: torch.Tensor, t: torch.Tensor, basis: str = "bernstein"
) -> torch.Tensor:
    """Stroke control points at times ``t``: coefficients (S, P, n + 1, 2) -> (T, S, P, 2)."""
    if coefficients.ndim != 4:
        raise ShapeError("coefficients", ("S", "P", "n+1", 2), tuple(coefficients.shape))
    return evaluate(coefficients, t, basis).permute(2, 0, 1, 3)


def elevate_degree(coefficients: torch.Tensor, times: int = 1) -> torch.Tensor:
    """Bernstein coefficients of the same curves written with degree n + ``times``.

    Uses q'_i = (i / (n + 1)) q_{i-1} + (1 - i / (n + 1)) q_i, once per step; the curves are
    unchanged (up to rounding), so an optimisation can continue at a higher degree.

    Args:
        coefficients: (..., n + 1, 2) Bernstein coefficients.
    """
    import torch

    result = coefficients
    for _ in range(times):
        n = result.shape[-2] - 1
        i = torch.arange(n + 2, dtype=result.dtype, device=result.device).unsqueeze(-1)
        weight = i / (n + 1)
        pad = torch.zeros_like(result[..., :1, :])
        shifted = torch.cat([pad, result], dim=-2)
        same = torch.cat([result, pad], dim=-2)
        result = weight * shifted + (1 - weight) * same
    return result


def default_degree(num_frames: int) -> int:
    """The paper's default degree for a clip of ``num_frames`` frames: N_f / 4 (at least 1)."""
    return max(1, math.floor(num_frames / 4))


def spline_degree_for_spacing(num_frames: int, knot_spacing: float) -> int:
    """The ``degree`` (coefficients - 1) of a cubic B-spline with knots every ``knot_spacing``
    frames over a clip of ``num_frames`` frames: ceil((N_f - 1) / spacing) pieces, + 3."""
    if not knot_spacing > 0:
        raise ValueError(f"knot spacing must be positive, got {knot_spacing!r}")
    pieces = max(1, math.ceil((num_frames - 1) / knot_spacing))
    return pieces + 2
