"""Tiny optimisation problems: real plugins, a few strokes on small frames, the geometric loss
alone (the loop's own tests: settling, respawning)."""

from __future__ import annotations

import numpy as np

from dmt_core import get_plugin
from dmt_core.pipeline.optimise import Problem


def geometric_problem(
    frames: np.ndarray,
    coefficients: np.ndarray,
    width: float,
    spares: np.ndarray | None = None,
) -> Problem:
    """(T, S, S, 3) frames and (N, 4, n + 1, 2) coefficients, every stroke ``width`` px wide,
    no tracks, the soft rasterizer and the kornia encoder."""
    count = len(frames)
    return Problem(
        coefficients=coefficients,
        widths=np.full((count, len(coefficients)), width),
        frames=frames,
        track_positions=np.zeros((count, 0, 2)),
        track_visible=np.zeros((count, 0), bool),
        rasterizer=get_plugin("rasterizer", "soft"),
        encoder=get_plugin("encoder", "kornia"),
        losses={"geometric": get_plugin("loss", "geometric")},
        weights={"geometric": 1.0},
        spares=spares,
    )
