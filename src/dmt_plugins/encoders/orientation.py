"""Oriented edge energy with a hand-written backward: the ``kornia`` encoder's inner loop.

For a gradient field (gx, gy) with magnitude m and unit direction u = (gx, gy) / m, the energy
in orientation bin k (angle theta_k over 180 degrees) is

    e_k = m * (a_k^2)^(K / 2),   a_k = u . (cos theta_k, sin theta_k),

smooth, unsigned votes (cos^2 of the angle to the bin, sharpened). Autograd would keep and
walk back through every (B, K, H, W) intermediate of that chain; its backward is closed-form:

    de_k/dgx = K (a_k^2)^(K/2 - 1) a_k cos theta_k - (K - 1) v_k ux   (v_k = (a_k^2)^(K/2))

and the same with sin theta_k and uy for gy, so the backward recomputes a_k from the two saved
(B, 1, H, W) fields and sums over k: about half of autograd's time for the chain on CPU.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch


def oriented_energy(gx: torch.Tensor, gy: torch.Tensor, orientations: int) -> torch.Tensor:
    """(B, 1, H, W) gradient components -> (B, K, H, W) energy per orientation bin, K =
    ``orientations``; differentiable with respect to both components."""
    return _OrientedEnergy.apply(gx, gy, orientations)


def _power(values: torch.Tensor, exponent: float) -> torch.Tensor:
    """``values ** exponent``; a whole exponent by squaring and multiplying (the default's 4
    and 3: two products each, cheaper than ``pow`` on CPU)."""
    if exponent != int(exponent) or exponent < 1:
        return values**exponent
    result, base, remaining = None, values, int(exponent)
    while remaining:
        if remaining & 1:
            result = base if result is None else result * base
        remaining >>= 1
        if remaining:
            base = base * base
    assert result is not None  # exponent >= 1: one product at least
    return result


def _bins(orientations: int, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(1, K, 1, 1) cosines and sines of the bins' angles."""
    angles = torch.arange(orientations, device=like.device, dtype=like.dtype)
    angles = (angles * math.pi / orientations).view(1, -1, 1, 1)
    return torch.cos(angles), torch.sin(angles)


class _Votes(NamedTuple):
    """What both passes compute from (gx, gy): (B, 1, H, W) magnitude and unit components,
    (B, K, H, W) alignments a_k and their squares, (1, K, 1, 1) bin cosines and sines."""

    magnitude: torch.Tensor
    ux: torch.Tensor
    uy: torch.Tensor
    alignment: torch.Tensor
    squared: torch.Tensor
    cosines: torch.Tensor
    sines: torch.Tensor


def _votes(gx: torch.Tensor, gy: torch.Tensor, orientations: int) -> _Votes:
    # The epsilon keeps m > 0 where a saturated line drawing leaves no gradient; the unit
    # components come first, because products of raw ~1e-20 gradients are subnormal floats,
    # which CPUs handle many times slower.
    magnitude = torch.sqrt(gx * gx + gy * gy + 1e-12)
    ux, uy = gx / magnitude, gy / magnitude
    cosines, sines = _bins(orientations, gx)
    alignment = ux * cosines + uy * sines
    return _Votes(magnitude, ux, uy, alignment, alignment * alignment, cosines, sines)


class _OrientedEnergy(torch.autograd.Function):
    @staticmethod
    def forward(ctx, gx: torch.Tensor, gy: torch.Tensor, orientations: int) -> torch.Tensor:
        ctx.save_for_backward(gx, gy)
        ctx.orientations = orientations
        votes = _votes(gx, gy, orientations)
        return votes.magnitude * _power(votes.squared, orientations / 2)

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, None]:
        gx, gy = ctx.saved_tensors
        k = ctx.orientations
        v = _votes(gx, gy, k)
        weighted = grad * _power(v.squared, k / 2 - 1) if k > 2 else grad
        slope = weighted * v.alignment  # G_k (a_k^2)^(K/2 - 1) a_k
        along = (weighted * v.squared).sum(1, keepdim=True)  # sum_k G_k v_k
        grad_gx = k * (slope * v.cosines).sum(1, keepdim=True) - (k - 1) * along * v.ux
        grad_gy = k * (slope * v.sines).sum(1, keepdim=True) - (k - 1) * along * v.uy
        return grad_gx, grad_gy, None
