"""The ``lk`` tracker: pyramidal Lucas-Kanade with a forward-backward check, both directions.

Each query (t, x, y) is tracked from its own frame forwards to the end of the clip and
backwards to its start (as CoTracker's bidirectional queries), so queries seeded on several
frames cover the whole clip. At every step a point is tracked frame-to-frame and back again; it
stays visible only while LK converges, the round trip returns within ``fb_threshold`` pixels and
the point stays in frame. A point that fails is marked invisible and carried along with the
median motion of its nearest reliable neighbours. Frames are streamed: memory holds two frames
(plus a chunk when walking a video file backwards) and the track arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.tracks import Tracks
from dmt_core.data.video import Video
from dmt_core.plugin.interfaces import BaseTracker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback, ProgressStage
from dmt_plugins.trackers.common import Clip, SamplingOptions, inside, sample_queries
from dmt_plugins.trackers.propagation import carry_with_neighbours

#: step(previous_frame, current_frame, points (N, 2), guess (N, 2)) -> (moved (N, 2), good (N,))
Step = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class LucasKanadeOptions(SamplingOptions):
    window: int = option(15, "Lucas-Kanade window side in pixels", minimum=5, maximum=101)
    levels: int = option(5, "pyramid levels above the full resolution", minimum=0, maximum=8)
    fb_threshold: float = option(
        1.0, "forward-backward round-trip error allowed, pixels", minimum=0.01
    )
    normalise: bool = option(True, "local contrast normalisation of frames (robust to shading)")


class LucasKanadeTracker(BaseTracker):
    """Bidirectional, forward-backward-checked pyramidal Lucas-Kanade (see the module)."""

    name: ClassVar[str] = "lk"
    summary: ClassVar[str] = (
        "pyramidal Lucas-Kanade (OpenCV), bidirectional, forward-backward checked"
    )
    Options: ClassVar[type] = LucasKanadeOptions

    def track(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        queries: np.ndarray | None = None,
        masks: np.ndarray | None = None,
        progress: ProgressCallback | None = None,
    ) -> Tracks:
        return track_by_steps(self.options, video, frames, queries, masks, progress, self._step)

    def _step(
        self, previous: np.ndarray, current: np.ndarray, points: np.ndarray, guess: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """LK from ``points`` (starting the search at ``guess``) and back; (moved, good)."""
        import cv2

        o = self.options
        settings = {
            "winSize": (o.window, o.window),
            "maxLevel": o.levels,
            "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01),
            "flags": cv2.OPTFLOW_USE_INITIAL_FLOW,
        }
        start = points.reshape(-1, 1, 2).astype(np.float32)
        initial = guess.reshape(-1, 1, 2).astype(np.float32)
        moved, ok, _ = cv2.calcOpticalFlowPyrLK(previous, current, start, initial, **settings)
        back, ok_back, _ = cv2.calcOpticalFlowPyrLK(
            current, previous, moved, start.copy(), **settings
        )
        moved, back = moved.reshape(-1, 2), back.reshape(-1, 2)
        error = np.linalg.norm(back - points, axis=-1)
        good = ok.ravel().astype(bool) & ok_back.ravel().astype(bool) & (error < o.fb_threshold)
        return moved, good


def track_by_steps(
    options: Any,
    video: Video,
    frames: FrameRange,
    queries: np.ndarray | None,
    masks: np.ndarray | None,
    progress: ProgressCallback | None,
    step: Step,
) -> Tracks:
    """The frame-to-frame trackers' common body: clip, queries, both sweeps with ``step``."""
    o = options
    clip = Clip.of(video, frames, o.scale, o.normalise)
    query = prepare_queries(clip, queries, masks, o.points, o.seed_frames, o.sampling, o.seed)
    with ProgressStage(progress, "tracking", total=2 * (len(clip) - 1)) as stage:
        positions, visible = sweep_both_ways(clip, query, step, stage)
    return Tracks(clip.to_video(positions), visible, video.fps, video.size, clip.first)


def prepare_queries(
    clip: Clip,
    queries: np.ndarray | None,
    masks: np.ndarray | None,
    count: int,
    seed_frames: int,
    sampling: str,
    seed: int,
) -> np.ndarray:
    """(N, 3) queries (local t, x, y) in clip coordinates, from the caller's (video frame
    numbers and pixels) or sampled."""
    from dmt_core.errors import InputError

    if masks is not None and len(masks) != len(clip):
        raise InputError(
            f"{len(masks)} masks for the {len(clip)} tracked frames [{clip.first}, {clip.stop}); "
            "give the masks of the tracked range"
        )
    if queries is None:
        return sample_queries(
            clip, count, seed_frames, sampling, masks, np.random.default_rng(seed)
        )
    query = np.asarray(queries, np.float64).reshape(-1, 3).copy()
    if not np.isfinite(query).all():
        raise InputError("queries must be finite (t, x, y) rows")
    query[:, 0] = np.round(query[:, 0]) - clip.first
    if (query[:, 0] < 0).any() or (query[:, 0] >= len(clip)).any():
        raise InputError(f"query frames must lie in the tracked range [{clip.first}, {clip.stop})")
    query[:, 1:] = clip.to_clip(query[:, 1:])
    return query.astype(np.float32)


def sweep_both_ways(
    clip: Clip, query: np.ndarray, step, stage: ProgressStage
) -> tuple[np.ndarray, np.ndarray]:
    """Track every query from its frame to both ends of the clip with ``step(prev, cur, p) ->
    (moved, good)``; returns clip-coordinate positions (T, N, 2) and visibility (T, N)."""
    frames, count = len(clip), len(query)
    positions = np.full((frames, count, 2), np.nan, np.float32)
    visible = np.zeros((frames, count), bool)
    start = query[:, 0].astype(int)
    positions[start, np.arange(count)] = query[:, 1:]
    visible[start, np.arange(count)] = True
    for direction, frames_in_order in ((1, clip.forward()), (-1, clip.backward())):
        previous_frame = None
        previous_index = -1
        for index, frame in frames_in_order:
            if previous_frame is not None:
                # Points started at or before the previous frame (in walking order) move on.
                started = start <= previous_index if direction == 1 else start >= previous_index
                if started.any():
                    _advance(
                        positions,
                        visible,
                        previous_index,
                        index,
                        started,
                        previous_frame,
                        frame,
                        step,
                        clip.size,
                    )
                stage.advance()
            previous_frame, previous_index = frame, index
    return positions, visible


def _advance(
    positions, visible, previous_index, index, started, previous_frame, frame, step, size
) -> None:
    ids = np.flatnonzero(started)
    before = positions[previous_index, ids]
    # Constant-velocity guess from the step before, where there is one.
    earlier = 2 * previous_index - index
    guess = before.copy()
    if 0 <= earlier < positions.shape[0]:
        velocity = before - positions[earlier, ids]
        known = np.isfinite(velocity).all(-1)
        guess[known] += velocity[known]
    moved, good = step(previous_frame, frame, before, guess)
    good &= inside(moved, size)
    reliable = good & visible[previous_index, ids]
    result = moved.copy()
    lost = ~good
    result[lost] = carry_with_neighbours(before, moved, reliable, lost)
    positions[index, ids] = result
    # A point lost earlier counts again once LK and its round trip agree on it.
    visible[index, ids] = good & inside(result, size)
