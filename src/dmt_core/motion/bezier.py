"""Cubic Bezier chains, the curves every stroke is drawn as.

A stroke's P = 3k + 1 control points (x, y) are k cubics end to end: cubic i has points
3i .. 3i + 3, its last point the next one's first. :func:`cubic_weights` is the one place
their Bernstein weights are written; metrics, losses and exporters sample strokes with it.
"""

from __future__ import annotations

from typing import Any

import numpy as np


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
