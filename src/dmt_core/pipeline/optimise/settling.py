"""When a sketch is done: the loss on fixed check frames stops falling (``RunConfig.settle``).

A step's own loss is one random frame's, and frames differ in difficulty more than a hundred
steps improve any one of them, so the loss of the steps says little about progress. Every
:data:`SETTLE_EVERY` steps the loop scores the sketch, without gradients, on the same
:data:`SETTLE_FRAMES` frames spread over the clip (the check loss: a fixed cost whatever the
clip's length); the sketch has settled when the best check loss of the last
:data:`SETTLE_WINDOW` steps is not ``threshold`` (a share) below the best one before them.
The threshold and window are chosen on the dev clips (docs/pipeline.md).

Where ``RunConfig.rate_decay`` is below 1 a settled sketch is not left where the constant step
size has it (every stroke still moving by a few pixels, as one random frame a step pulls it):
the step size falls linearly to that share over the next :data:`FALL_STEPS` steps, and the run
ends there (:func:`fall`). A run that never settles falls over its last ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dmt_core.pipeline.settings.run_config import (
    FALL_STEPS,
    SETTLE_EVERY,
    SETTLE_FRAMES,
    SETTLE_WINDOW,
)


def fall(settled_at: int | None, iterations: int, decay: float) -> tuple[int, int] | None:
    """The steps ``(first, end)`` over which the step size falls to ``decay``: the
    :data:`FALL_STEPS` from the step the sketch settled at, or, while it has not, the last
    ones of ``iterations`` (at most its second half: a short run keeps its first half at full
    rate); never past ``iterations``. None: it stays constant (decay 1)."""
    if decay >= 1:
        return None
    first = settled_at if settled_at is not None else max(iterations // 2, iterations - FALL_STEPS)
    return first, max(first, min(first + FALL_STEPS, iterations))


def rate_factor(iteration: int, span: tuple[int, int] | None, decay: float) -> float:
    """The share of the learning rate the step after ``iteration`` accepted ones takes: 1
    before the fall ``span`` (:func:`fall`), then linearly down to ``decay`` at its last step."""
    if span is None or iteration < span[0]:
        return 1.0
    first, end = span
    return max(decay, 1 - (1 - decay) * (iteration + 1 - first) / max(1, end - first))


def last_step(settled_at: int | None, iterations: int, decay: float) -> int:
    """How many steps the loop takes: ``iterations``, or once it settled, the end of its fall
    (the step it settled at where the rate stays constant)."""
    if settled_at is None:
        return iterations
    span = fall(settled_at, iterations, decay)
    return settled_at if span is None else span[1]


def check_frames(frame_count: int) -> np.ndarray:
    """The frame indices the check loss is computed on: up to :data:`SETTLE_FRAMES`, evenly
    spread, first and last included."""
    count = min(SETTLE_FRAMES, frame_count)
    return np.unique(np.round(np.linspace(0, frame_count - 1, count)).astype(int))


@dataclass
class Settling:
    """The check losses and the test on them.

    Attributes:
        threshold: the share the best check loss must fall by over the window to go on
            (0: never settle).
        checks: every (iteration, check loss) pair so far, oldest first (the loop's
            ``Outcome.checks``, the same list).
        start: the index in ``checks`` of the first one since the window last started.
    """

    threshold: float
    checks: list[tuple[int, float]] = field(default_factory=list)
    start: int = 0

    def due(self, iteration: int) -> bool:
        """Whether the check loss is wanted after ``iteration`` steps."""
        return self.threshold > 0 and iteration % SETTLE_EVERY == 0

    def observe(self, iteration: int, loss: float) -> float | None:
        """Keep the check loss of ``iteration``; returns the share by which the best one fell
        over the last :data:`SETTLE_WINDOW` steps, once the kept losses cover them, else
        None."""
        self.checks.append((iteration, loss))
        kept = self.checks[self.start :]
        before = [value for step, value in kept if step <= iteration - SETTLE_WINDOW]
        if not before:
            return None
        recent = [value for step, value in kept if step > iteration - SETTLE_WINDOW]
        best_before = min(before)
        if not np.isfinite(best_before) or best_before <= 0:
            return None
        return (best_before - min(recent)) / best_before

    def settled(self, fell: float | None) -> bool:
        return fell is not None and fell < self.threshold

    def restart(self) -> None:
        """Start the window again from the next check (strokes were replaced: the loss jumps,
        and must settle again)."""
        self.start = len(self.checks)

    def message(
        self, iteration: int, fell: float, frames: int, span: tuple[int, int] | None
    ) -> str:
        """Why the loop stops: it settled after ``iteration`` steps, then fell over ``span``."""
        said = (
            f"the loss on {frames} check frames fell {100 * max(fell, 0):.2f}% over the "
            f"{SETTLE_WINDOW} steps to step {iteration} (under --settle {self.threshold:g})"
        )
        if span is None:
            return f"stopped at step {iteration}: {said}; more steps no longer change the sketch"
        return (
            f"stopped at step {span[1]}: {said}, then the step size fell over "
            f"{span[1] - span[0]} steps (--rate-decay)"
        )
