"""Where a clip loops: the frame that returns to the first one's pose, found from its tracks.

A looped animation (``--loop``) plays its frames 0 .. e - 1 and then frame 0 again, where frame
e is the clip's first return to the pose of frame 0: its trajectories are periodic in time, so
t = 1 (frame e) is t = 0. The return is measured, not assumed: for each frame e in the clip's
second half, the median distance of the tracked points from where they were in frame 0 (points
seen in both), against the clip's typical frame step (the median over steps of the median
point move). The latest frame within :data:`CLOSE_WITHIN` steps of frame 0 that is nearer than
its neighbours ends the cycle; where none is, the clip does not loop by itself and the whole
clip is used, its two ends blended by the periodic trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A frame returns to frame 0 when its points lie within this many typical frame steps of it.
CLOSE_WITHIN = 1.0


@dataclass(frozen=True)
class Cycle:
    """The frames a loop uses.

    Attributes:
        end: index (into the run's frames) of the frame that closes the loop: t = 1, shown as
            frame 0; the loop plays ``end`` frames.
        gap: how far that frame lies from frame 0, in typical frame steps.
        found: whether the clip returns to frame 0's pose (else ``end`` is the last frame and
            the loop's ends are blended).
    """

    end: int
    gap: float
    found: bool

    def describe(self, indices: np.ndarray) -> str:
        """The run's note on the loop, naming video frames ``indices`` (the run's)."""
        first, closing = int(indices[0]), int(indices[self.end])
        if self.found:
            return (
                f"loop: frames {first}-{closing - 1}, {self.end} frames (frame {closing} returns "
                f"to frame {first}'s pose, {self.gap:.2f} frame steps from it)"
            )
        return (
            f"loop: the clip does not return to frame {first}'s pose (its nearest return lies "
            f"{self.gap:.1f} frame steps from it, over {CLOSE_WITHIN:g}): the whole clip loops, "
            "its ends blended"
        )


def find_cycle(positions: np.ndarray, visible: np.ndarray) -> Cycle:
    """The cycle of tracks (F, N, 2) with visibility (F, N) (any pixel frame; F >= 2)."""
    count = len(positions)
    steps = [_median_distance(positions, visible, k, k + 1) for k in range(count - 1)]
    step = float(np.nanmedian(steps)) if np.isfinite(steps).any() else np.nan
    if not step > 0:  # nothing moves (or nothing is seen): the clip is its own loop
        return Cycle(count - 1, 0.0, True)
    candidates = range(max(1, count // 2), count)
    gaps = np.full(count, np.inf)
    for end in candidates:
        gaps[end] = _median_distance(positions, visible, 0, end) / step
    returns = [
        end
        for end in candidates
        if gaps[end] <= CLOSE_WITHIN
        and gaps[end] <= gaps[end - 1]
        and (end == count - 1 or gaps[end] <= gaps[end + 1])
    ]
    if returns:
        return Cycle(returns[-1], float(gaps[returns[-1]]), True)
    nearest = float(np.min(gaps[np.isfinite(gaps)])) if np.isfinite(gaps).any() else np.inf
    return Cycle(count - 1, nearest, False)


def _median_distance(positions: np.ndarray, visible: np.ndarray, a: int, b: int) -> float:
    """Median distance between frames ``a`` and ``b`` of the points seen in both (NaN: none)."""
    both = visible[a] & visible[b]
    if not both.any():
        return np.nan
    return float(np.median(np.linalg.norm(positions[b, both] - positions[a, both], axis=-1)))
