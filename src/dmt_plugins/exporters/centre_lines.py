"""How the exporters that draw pixels follow a stroke: its centre line as a polyline, fine
enough that no pixel of a drawn stroke shows the corners between its pieces."""

from __future__ import annotations

import numpy as np

from dmt_core.motion.bezier import stroke_samples

#: Straight pieces per cubic of a drawn stroke's centre line.
PIECES_PER_CUBIC = 24


def polyline(points: np.ndarray) -> np.ndarray:
    """(P, 2) control points of a cubic chain -> (M, 2) points along it, PIECES_PER_CUBIC
    pieces per cubic, both ends included (:func:`dmt_core.motion.bezier.stroke_samples`)."""
    return stroke_samples(points[None, None], PIECES_PER_CUBIC)[0, 0]
