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
    """The square ``box`` of a video shown on a ``size`` x ``size`` canvas.

    ``box`` is one (x0, y0, side) or an array (..., 3) of them that broadcasts against the
    points' leading axes: boxes (F, 1, 3) map points (F, N, 2) frame by frame.
    """

    box: Box | np.ndarray
    size: int

    @property
    def scale(self) -> float:
        """Canvas pixels per video pixel (of a single box)."""
        return self.size / float(np.asarray(self.box, np.float64).reshape(3)[2])

    def matrix(self) -> np.ndarray:
        """(2, 3) the affine map video pixels -> canvas pixels of a single box, as
        ``cv2.warpAffine`` takes it (the same map as :meth:`to_canvas`)."""
        x0, y0, _ = np.asarray(self.box, np.float64).reshape(3)
        scale = self.scale
        return np.array(
            [
                [scale, 0, -x0 * scale + 0.5 * scale - 0.5],
                [0, scale, -y0 * scale + 0.5 * scale - 0.5],
            ]
        )

    def _corner_and_scale(self) -> tuple[np.ndarray, np.ndarray]:
        box = np.asarray(self.box, np.float64)
        return box[..., :2], self.size / box[..., 2:3]

    def to_canvas(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) video pixels -> canvas pixels (float64)."""
        corner, scale = self._corner_and_scale()
        return (np.asarray(points, np.float64) - corner + 0.5) * scale - 0.5

    def to_video(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) canvas pixels -> video pixels (float64); the inverse of :meth:`to_canvas`."""
        corner, scale = self._corner_and_scale()
        return (np.asarray(points, np.float64) + 0.5) / scale - 0.5 + corner
