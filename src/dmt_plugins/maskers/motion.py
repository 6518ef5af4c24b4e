"""The ``tracks`` masker: the object is what moves.

Tracks points through the clip (any tracker plugin, ``lk`` by default), keeps in each frame the
visible points whose motion over the neighbouring frames exceeds ``min_motion`` (relative to the
camera's, with ``camera``: less what a homography fitted to the points near the frame's border
predicts; on the handheld DAVIS clips this raised mean J from 0.09 to 0.44, docs/pipeline.md),
and turns them
into a region: a disc around each, a morphological closing, holes filled, the largest part kept,
the discs' margin eroded away.
For clips with a moving object on a still background and no mask at hand.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.video import Video
from dmt_core.pipeline.settings.run_plugins import DEFAULT_PLUGINS
from dmt_core.plugin.interfaces import BaseMasker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback, ProgressStage, within
from dmt_plugins.maskers.common import filled_outlines


@dataclass(frozen=True)
class MotionMaskerOptions:
    # Its own tracker, not the run's --tracker: it needs points all over the frame (the
    # background's give the camera's motion), which a vertex or masked tracker does not give.
    tracker: str = option(
        DEFAULT_PLUGINS["tracker"], "tracker plugin that finds the moving points (its own)"
    )
    points: int = option(2000, "points to track", minimum=10, maximum=10000)
    min_motion: float = option(1.5, "pixels per frame above which a point is moving", minimum=0)
    camera: bool = option(True, "measure motion relative to the background's (camera) motion")
    radius: float = option(
        0.03, "disc radius around moving points, share of the frame's side", minimum=0.001
    )


class MotionMasker(BaseMasker):
    """Masks from moving tracked points; see the module."""

    name: ClassVar[str] = "tracks"
    summary: ClassVar[str] = "object masks from the region covered by moving tracked points"
    Options: ClassVar[type] = MotionMaskerOptions

    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        import cv2

        from dmt_core.plugin.registry import default_registry

        o = self.options
        tracker = default_registry().create("tracker", o.tracker, {"points": o.points})
        tracks = tracker.track(video, frames, progress=within(progress, "masking"))
        positions, visible = tracks.positions, tracks.visible
        step = relative_steps(positions, visible, video.size, o.camera)
        speed = np.zeros(visible.shape)
        speed[1:] += step
        speed[:-1] += step
        speed[1:-1] /= 2
        width, height = video.size
        radius = max(1, round(o.radius * max(width, height)))
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
        result = np.zeros((tracks.num_frames, height, width), bool)
        with ProgressStage(progress, "masking", total=tracks.num_frames) as stage:
            for t in range(tracks.num_frames):
                canvas = np.zeros((height, width), np.uint8)
                for x, y in positions[t][visible[t] & (speed[t] > o.min_motion)]:
                    cv2.circle(canvas, (round(float(x)), round(float(y))), radius, 1, -1)
                canvas = cv2.morphologyEx(canvas, cv2.MORPH_CLOSE, kernel)
                # The discs reach past the points: fill, then take their margin off again.
                filled = filled_outlines(canvas, largest_only=True).astype(np.uint8)
                result[t] = cv2.erode(filled, kernel) > 0
                stage.advance()
        return result


#: The border ring (share of each side) whose points show the camera's motion.
BORDER = 0.15


def relative_steps(
    positions: np.ndarray, visible: np.ndarray, size: tuple[int, int], camera: bool
) -> np.ndarray:
    """(T - 1, N) how far each point moves between frames t and t + 1 (0 where not seen in
    both); with ``camera``, relative to the background: less the motion that a homography fitted
    (RANSAC) to the points near the frame's border predicts, so a panning camera does not make
    everything "move". With fewer than 8 such points (a plain background) the camera is taken
    to be still."""
    import cv2

    width, height = size
    steps = np.zeros((max(0, len(positions) - 1), positions.shape[1]))
    for t in range(len(steps)):
        both = visible[t] & visible[t + 1]
        a, b = positions[t][both].astype(np.float64), positions[t + 1][both].astype(np.float64)
        predicted = a
        x, y = a[:, 0] / width, a[:, 1] / height
        edge = (np.minimum(x, 1 - x) < BORDER) | (np.minimum(y, 1 - y) < BORDER)
        if camera and edge.sum() >= 8:
            matrix, _ = cv2.findHomography(a[edge], b[edge], cv2.RANSAC, 2.0)
            if matrix is not None:
                predicted = cv2.perspectiveTransform(a[None], matrix)[0]
        steps[t, both] = np.linalg.norm(b - predicted, axis=-1)
    return steps
