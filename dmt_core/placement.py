"""Where a square canvas lies in a video, and moving points between the two pixel frames.

Both frames follow OpenCV's convention (pixel centres at integer coordinates). The canvas shows
the square ``box = (x0, y0, side)`` of the video (video pixels, ``(x0, y0)`` the corner of its
top-left pixel), resampled to ``size`` x ``size`` canvas pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from dmt_core.animation import SketchAnimation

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


#: Where exports put the sketch: ``crop``, the square canvas it was optimised on; ``video``, the
#: video's own pixel frame (its width and height, the strokes where the object is).
PLACEMENTS = ("crop", "video")
DEFAULT_PLACEMENT = "crop"


def check_placement(placement: str) -> str:
    """Return ``placement`` if it is one of :data:`PLACEMENTS`, else raise an InputError."""
    from dmt_core.errors import InputError

    if placement not in PLACEMENTS:
        raise InputError(f"unknown placement {placement!r}; choose {' or '.join(PLACEMENTS)}")
    return placement


def canvas_record(animation: SketchAnimation) -> dict[str, Any]:
    """The animation's record of where its canvas lies in its video (``metadata["canvas"]``:
    ``video_indices``, ``box``, ``video_size``), refused in one line where it lacks one."""
    from dmt_core.errors import InputError

    record = dict(animation.metadata).get("canvas") or {}
    missing = [key for key in ("video_indices", "box", "video_size") if key not in record]
    if missing:
        raise InputError(
            f"the animation does not record {', '.join(missing)} of its video (made by an older "
            "dmt or not by `dmt run`); run `dmt run` again to place it in the video"
        )
    return record


def in_video_frame(animation: SketchAnimation) -> SketchAnimation:
    """The same animation in its video's pixel frame: canvas = the video's (W, H), control
    points moved by :meth:`CanvasBox.to_video`, widths scaled with them. Already placed: itself.

    Exact for every basis: the map is affine, so it applies to the trajectory coefficients
    (:func:`dmt_core.bases.constant_coefficients` carries the translation).
    """
    from dmt_core.animation import SketchAnimation
    from dmt_core.bases import constant_coefficients

    record = canvas_record(animation)
    if record.get("placement") == "video":
        return animation
    where = CanvasBox(tuple(record["box"]), int(animation.canvas_size[0]))  # type: ignore[arg-type]
    origin = where.to_video(np.zeros(2))
    ones = np.asarray(constant_coefficients(animation.basis, animation.degree + 1))
    dtype = animation.coefficients.dtype
    coefficients = animation.coefficients / where.scale + ones[:, None] * origin
    metadata = dict(animation.metadata)
    metadata["canvas"] = {**record, "placement": "video"}
    return SketchAnimation(
        coefficients.astype(dtype),
        (animation.widths / where.scale).astype(animation.widths.dtype),
        tuple(record["video_size"]),  # type: ignore[arg-type]
        animation.duration,
        animation.fps,
        animation.basis,
        metadata,
    )


def place(animation: SketchAnimation, placement: str) -> SketchAnimation:
    """``animation`` as exports with ``placement`` (one of :data:`PLACEMENTS`) draw it."""
    return in_video_frame(animation) if check_placement(placement) == "video" else animation
