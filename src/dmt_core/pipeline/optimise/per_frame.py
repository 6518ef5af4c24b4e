"""The per-frame ablation (``--representation per-frame``): CLIPasso applied frame by frame.

Each frame gets its own control points, initialised from the previous frame's result (the first
from the same initial strokes as DMT), optimised alone with the same losses but consistency (it
needs trajectories), for the same total budget of frame renders as the DMT run:
``iterations x batch_frames / frames`` steps per frame. The result is stored as a clamped cubic
B-spline that interpolates the per-frame control points, so it plays, exports and is measured
like any animation, showing exactly what each frame optimised. It has frames + 2 coefficients,
so that its knots fall on the frames: with one coefficient per frame the knots drift against
the frames and the interpolation is ill-conditioned (condition number 2e7 at 104 frames, 1e17
at 289, where the fit missed its own points by thousands of pixels).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from dmt_core.motion.trajectory import evaluate, fit
from dmt_core.pipeline.optimise.loop import Optimisation, OptimisationResult
from dmt_core.pipeline.optimise.objective import Problem
from dmt_core.pipeline.optimise.schedule import Outcome
from dmt_core.pipeline.settings.run_config import RunConfig
from dmt_core.progress import ProgressCallback


def optimise_per_frame(
    problem: Problem, config: RunConfig, progress: ProgressCallback | None = None
) -> OptimisationResult:
    """Returns B-spline coefficients (S, P, T + 2, 2) through the per-frame results, the losses
    and the frames' outcomes combined (the problem's tracks and consistency loss are not used)."""
    coefficients, widths, frames_rgb = problem.coefficients, problem.widths, problem.frames
    frames = len(frames_rgb)
    first = torch.zeros(1, dtype=torch.float64)  # the first frame's time
    start = evaluate(torch.from_numpy(coefficients).double(), first, problem.basis)[..., 0, :]
    steps = max(1, round(config.iterations * min(config.batch_frames, frames) / frames))
    # Every frame its share of the budget: the ablation compares at the same cost.
    single = dataclasses.replace(
        config, iterations=steps, batch_frames=1, chunk_frames=1, basis="bernstein", settle=0.0
    )
    kept = {name: loss for name, loss in problem.losses.items() if name != "consistency"}
    current = start.numpy()[:, :, None, :]  # (S, P, 1, 2): a constant "trajectory"
    spares = spares_per_frame(problem.spares, frames, problem.basis)
    per_frame: list[Any] = []
    history: list[Any] = []
    outcome = Outcome()
    empty_tracks = np.zeros((1, 0, 2), np.float32)
    for index in range(frames):
        one_frame = dataclasses.replace(
            problem,
            coefficients=current,
            widths=widths[index : index + 1],
            frames=frames_rgb[index : index + 1],
            targets=None if problem.targets is None else problem.targets[index : index + 1],
            track_positions=empty_tracks,
            track_visible=np.zeros((1, 0), bool),
            losses=kept,
            spares=None if spares is None else spares[index],
            basis="bernstein",
        )
        result = Optimisation(one_frame, single).run(progress)
        outcome.events.extend({**e, "frame": index} for e in result.outcome.events)
        if result.outcome.stopped:
            outcome.stopped = f"frame {index}: {result.outcome.stopped}"
        per_frame.append(result.coefficients[:, :, 0])
        history.extend({**r, "frame": index} for r in result.history)
        current = result.coefficients
    points = torch.from_numpy(np.stack(per_frame, axis=2).astype(np.float64))  # (S, P, T, 2)
    return OptimisationResult(interpolating_spline(points).float().numpy(), history, outcome)


def spares_per_frame(spares: np.ndarray | None, frames: int, basis: str) -> np.ndarray | None:
    """The spare strokes' trajectories (K, P, n + 1, 2) as each frame's constant ones:
    (T, K, P, 1, 2), their points at the frame's time (a frame's loop respawns dots from its
    own frame's spares)."""
    if spares is None:
        return None
    times = torch.linspace(0, 1, frames, dtype=torch.float64)
    points = evaluate(torch.from_numpy(spares).double(), times, basis)  # (K, P, T, 2)
    return points.permute(2, 0, 1, 3)[:, :, :, None, :].numpy().astype(spares.dtype)


def interpolating_spline(points: torch.Tensor) -> torch.Tensor:
    """(S, P, T, 2) per-frame points -> (S, P, T + 2, 2) coefficients of the clamped cubic
    B-spline through them, its knots on the T frames (see the module)."""
    frames = points.shape[-2]
    times = torch.linspace(0, 1, frames, dtype=points.dtype, device=points.device)
    return fit(times, points, frames + 1, method="interp", basis="bspline")
