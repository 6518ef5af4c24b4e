"""Tiny optimisation problems: real plugins, a few strokes on small frames, the geometric loss
alone (the loop's own tests: settling, respawning)."""

from __future__ import annotations

import numpy as np

from dmt_core import get_plugin
from dmt_core.pipeline.optimise.objective import Problem
from dmt_core.pipeline.settings.run_config import RunConfig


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


def square_problem() -> Problem:
    """Three random strokes on six 32 px frames of a black square (the settling loops')."""
    generator = np.random.default_rng(0)
    frames = np.full((6, 32, 32, 3), 255, np.uint8)
    frames[:, 8:24, 8:24] = 0
    return geometric_problem(frames, generator.uniform(6, 26, (3, 4, 3, 2)), 1.5)


def flat_config(iterations: int, settle: float, rate_decay: float = 1.0) -> RunConfig:
    """At a learning rate too small to move anything the check loss is flat: a settling loop
    settles as soon as its window is covered."""
    return RunConfig(
        iterations=iterations,
        size=32,
        basis="bernstein",
        seed=0,
        settle=settle,
        learning_rate=1e-7,
        rate_decay=rate_decay,
    )
