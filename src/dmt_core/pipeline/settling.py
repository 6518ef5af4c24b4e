"""When a sketch is done: the strokes' motion over a window of steps (``RunConfig.settle``).

A step of Adam on one random frame moves every stroke a little whatever the state of the
sketch, so one step's motion says nothing; over :data:`SETTLE_WINDOW` steps that noise mostly
cancels, and what is left is how far the drawing still travels. Every :data:`SETTLE_EVERY`
steps the strokes' control points at :data:`SETTLE_TIMES` times along the clip are kept; once
the window is covered, the mean distance between the points now and a window ago is the
strokes' motion (canvas pixels, reported at 224 px). The threshold is chosen on the dev clips
(docs/pipeline.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dmt_core.pipeline.settings import SETTLE_EVERY, SETTLE_TIMES, SETTLE_WINDOW

#: The canvas side the threshold is stated at (as ``width_max``'s).
REFERENCE_SIZE = 224


def settle_times() -> np.ndarray:
    """(SETTLE_TIMES,) normalised times at which the strokes are compared."""
    return np.linspace(0.0, 1.0, SETTLE_TIMES)


@dataclass
class Settling:
    """The kept control points of the last window and the test on them.

    Attributes:
        threshold: mean motion over the window, pixels at 224 px, under which the sketch has
            settled (0: never).
        size: the canvas side, pixels.
        kept: (iteration, (SETTLE_TIMES, S, P, 2) control points) from oldest to newest, one
            per ``SETTLE_EVERY`` steps of the current window.
    """

    threshold: float
    size: int
    kept: list[tuple[int, np.ndarray]] = field(default_factory=list)

    def observe(self, iteration: int, points: np.ndarray) -> float | None:
        """Keep ``points`` (the strokes at :func:`settle_times`) of ``iteration``; returns the
        strokes' mean motion over the last :data:`SETTLE_WINDOW` steps (pixels at 224 px)
        once they are covered, else None."""
        self.kept.append((iteration, points))
        while self.kept[0][0] < iteration - SETTLE_WINDOW:
            self.kept.pop(0)
        first, before = self.kept[0]
        if first != iteration - SETTLE_WINDOW:
            return None
        moved = float(np.linalg.norm(points - before, axis=-1).mean())
        return moved * REFERENCE_SIZE / self.size

    def due(self, iteration: int) -> bool:
        """Whether ``iteration`` is one the strokes are kept at (a check is on)."""
        return self.threshold > 0 and iteration % SETTLE_EVERY == 0

    def settled(self, moved: float | None) -> bool:
        return moved is not None and moved < self.threshold

    def restart(self) -> None:
        """Forget the window (strokes were replaced: their jump is not the sketch moving)."""
        self.kept = []

    def message(self, iteration: int, moved: float) -> str:
        return (
            f"stopped at step {iteration}: the strokes moved {moved:.2f} px on average over "
            f"the last {SETTLE_WINDOW} steps (under --settle {self.threshold:g}); the sketch "
            "no longer changes"
        )

    def arrays(self) -> tuple[list[int], np.ndarray | None]:
        """The kept window as (iterations, (K, SETTLE_TIMES, S, P, 2) points or None)."""
        if not self.kept:
            return [], None
        return [step for step, _ in self.kept], np.stack([points for _, points in self.kept])

    def restore(self, steps: list[int], points: np.ndarray | None) -> None:
        """Put back a window saved by :meth:`arrays`."""
        self.kept = [] if points is None else list(zip(map(int, steps), points, strict=True))
