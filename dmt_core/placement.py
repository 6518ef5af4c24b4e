"""Where a square canvas lies in a video, and moving points between the two pixel frames.

Both frames follow OpenCV's convention (pixel centres at integer coordinates). The canvas shows
the square ``box = (x0, y0, side)`` of the video (video pixels, ``(x0, y0)`` the corner of its
top-left pixel), resampled to ``size`` x ``size`` canvas pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: (x0, y0, side) of a square of the video, in video pixels.
Box = tuple[float, float, float]


@dataclass(frozen=True)
class CanvasBox:
    """The square ``box`` of a video shown on a ``size`` x ``size`` canvas."""

    box: Box
    size: int

    @property
    def scale(self) -> float:
        """Canvas pixels per video pixel."""
        return self.size / self.box[2]

    def matrix(self) -> np.ndarray:
        """(2, 3) the affine map video pixels -> canvas pixels, as ``cv2.warpAffine`` takes it
        (the same map as :meth:`to_canvas`)."""
        x0, y0, _ = self.box
        scale = self.scale
        return np.array(
            [
                [scale, 0, -x0 * scale + 0.5 * scale - 0.5],
                [0, scale, -y0 * scale + 0.5 * scale - 0.5],
            ]
        )

    def to_canvas(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) video pixels -> canvas pixels (float64)."""
        x0, y0, _ = self.box
        return (np.asarray(points, np.float64) - np.array([x0, y0]) + 0.5) * self.scale - 0.5

    def to_video(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) canvas pixels -> video pixels (float64); the inverse of :meth:`to_canvas`."""
        x0, y0, _ = self.box
        return (np.asarray(points, np.float64) + 0.5) / self.scale - 0.5 + np.array([x0, y0])
