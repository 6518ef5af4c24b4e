"""Cubic Bezier chains, the curves every stroke is drawn as.

A stroke's P = 3k + 1 control points (x, y) are k cubics end to end: cubic i has points
3i .. 3i + 3, its last point the next one's first. :func:`cubic_weights` is the one place
their Bernstein weights are written; metrics, losses and exporters sample strokes with it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dmt_core.shape_checks import check_shape


def cubic_weights(u: Any) -> Any:
    """(U,) parameters in [0, 1] -> (U, 4) weights of a cubic's four control points
    (Bernstein polynomials of degree 3); a NumPy array gives one, a torch tensor a tensor
    (differentiable in ``u``)."""
    rest = 1 - u
    terms = (rest**3, 3 * u * rest**2, 3 * u**2 * rest, u**3)
    if isinstance(u, np.ndarray):
        return np.stack(terms, axis=-1)
    import torch

    return torch.stack(terms, dim=-1)


def stroke_samples(control_points: np.ndarray, per_segment: int = 8) -> np.ndarray:
    """Points along every stroke: (T, S, P, 2) control points of chains of cubic Beziers ->
    (T, S, K, 2), ``per_segment`` points per cubic at evenly spaced parameters (the chain's last
    end point included)."""
    bound = check_shape(control_points, ("T", "S", "P", 2), "control_points")
    segments = (bound["P"] - 1) // 3
    weights = cubic_weights(np.linspace(0, 1, per_segment, endpoint=False))  # (k, 4)
    pieces = [
        np.einsum("kc,tscd->tskd", weights, control_points[:, :, 3 * i : 3 * i + 4])
        for i in range(segments)
    ]
    return np.concatenate([*pieces, control_points[:, :, -1:]], axis=2)


#: A stroke shorter than this many times its drawn width is a dot.
DOT_LENGTH = 2.0


def dot_strokes(points: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """(S,) bool: the strokes of (T, S, K, 2) samples with (T, S) drawn widths that are dots,
    shorter than ``DOT_LENGTH`` x their width on at least half the frames."""
    lengths = np.linalg.norm(np.diff(points, axis=2), axis=-1).sum(-1)  # (T, S)
    return (lengths < DOT_LENGTH * widths).mean(axis=0) >= 0.5
