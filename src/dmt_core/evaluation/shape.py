"""Does the sketch draw the object's shape? Measures of where the ink lies against the object's
mask (docs/metrics.md, "Shape"): how far it spreads over the object, how much of the outline it
draws, how much lies outside, and the three ways a sketch fails to read: knots, tangles, dots.

The ink is the strokes' centre lines, sampled as polylines ((S, K, 2) points a frame, e.g. from
:func:`dmt_core.motion.bezier.stroke_samples`) and weighted by arc length; masks are (H, W)
bool in the same pixels. Distances are relative to the object's size (the longer side of its
mask's box), so the measures are the same at any resolution.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from dmt_core.motion.bezier import dot_strokes
from dmt_core.pipeline.initialisation.drawing import distance_outside, object_size
from dmt_core.shape_checks import check_shape

#: Ink within this share of the object's size of a place counts as drawing it (outline
#: coverage) and beyond it outside the mask counts as outside.
NEAR = 0.03
#: The ink density behind ``knot`` is the ink blurred by this share of the object's size.
KNOT_BLUR = 0.05
#: ``knot`` is the share of the ink in the densest this-share of the object's area.
DENSEST = 0.1
#: A stroke with more than this share of its length outside reaches out of the object.
REACH = 0.25


@dataclass(frozen=True)
class ShapeScores:
    """Medians over the frames scored (docs/metrics.md):

    Attributes:
        spread: sqrt(det cov(ink) / det cov(mask)): 1 for ink spread like the object's area,
            2 for a disc's outline, near 0 for a knot.
        outline_coverage: share of the mask's outline with ink within ``NEAR`` of it.
        ink_outside: share of the ink more than ``NEAR`` outside the mask.
        knot: share of the ink in the densest ``DENSEST`` of the object's area.
        crossings: crossings of stroke centre lines (self-crossings included) per stroke.
        reaching: share of strokes with more than ``REACH`` of their length outside.
        dots: strokes shorter than ``DOT_LENGTH`` x their width on at least half the frames.
    """

    spread: float
    outline_coverage: float
    ink_outside: float
    knot: float
    crossings: float
    reaching: float
    dots: int

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def shape_scores(points: np.ndarray, widths: np.ndarray, masks: np.ndarray) -> ShapeScores | None:
    """The measures of (T, S, K, 2) stroke samples with (T, S) drawn widths against (T, H, W)
    masks, all in one pixel frame; frames with an empty mask are skipped, None if all are."""
    bound = check_shape(points, ("T", "S", "K", 2), "points")
    check_shape(widths, (bound["T"], bound["S"]), "widths")
    check_shape(masks, (bound["T"], "H", "W"), "masks")
    frames = [frame_scores(p, m) for p, m in zip(points, masks, strict=True) if m.any()]
    if not frames:
        return None
    dots = dot_strokes(points[masks.any(axis=(1, 2))], widths[masks.any(axis=(1, 2))])
    median = {key: float(np.median([f[key] for f in frames])) for key in frames[0]}
    return ShapeScores(**median, dots=int(dots.sum()))


def frame_scores(points: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """The per-frame measures (all but ``dots``) of (S, K, 2) samples against an (H, W) mask."""
    size = object_size(mask)
    middles = 0.5 * (points[:, 1:] + points[:, :-1])  # (S, K - 1, 2): ink, by arc length
    lengths = np.linalg.norm(np.diff(points, axis=1), axis=-1)  # (S, K - 1)
    outside = _distance_outside(mask, middles) > NEAR * size
    total = lengths.sum()
    stroke_lengths = np.maximum(lengths.sum(1), 1e-12)
    return {
        "spread": spread(middles.reshape(-1, 2), lengths.ravel(), mask),
        "outline_coverage": outline_coverage(points, mask, NEAR * size),
        "ink_outside": float((lengths * outside).sum() / total) if total > 0 else 0.0,
        "knot": knot(middles.reshape(-1, 2), lengths.ravel(), mask, size),
        "crossings": crossings(points) / len(points),
        "reaching": float(((lengths * outside).sum(1) / stroke_lengths > REACH).mean()),
    }


def spread(ink: np.ndarray, weights: np.ndarray, mask: np.ndarray) -> float:
    """sqrt(det cov(ink) / det cov(mask pixels)) of (M, 2) ink points weighted (M,)."""
    if weights.sum() <= 0:
        return 0.0
    ys, xs = np.nonzero(mask)
    area = np.cov(np.stack([xs, ys]).astype(np.float64)) + np.eye(2) / 12  # pixels' own extent
    drawn = np.cov(ink.T, aweights=weights, bias=True)
    return float(np.sqrt(max(np.linalg.det(drawn), 0.0) / np.linalg.det(area)))


def ink_image(points: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: the (S, K, 2) polylines drawn 1 px wide (sub-pixel end points)."""
    import cv2

    image = np.zeros(shape, np.uint8)
    scaled = [np.round(p * 16).astype(np.int32) for p in points]  # 4 fractional bits
    cv2.polylines(image, scaled, False, 1, thickness=1, lineType=cv2.LINE_8, shift=4)
    return image > 0


def outline(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: the mask's pixels with a 4-neighbour outside it (or on the frame's edge)."""
    import cv2

    padded = np.pad(mask, 1).astype(np.uint8)
    inner = cv2.erode(padded, np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8))[1:-1, 1:-1]
    return mask & (inner == 0)


def outline_coverage(points: np.ndarray, mask: np.ndarray, near: float) -> float:
    """Share of the mask's outline pixels with ink within ``near`` pixels."""
    import cv2

    ink = ink_image(points, mask.shape)
    if not ink.any():
        return 0.0
    to_ink = cv2.distanceTransform((~ink).astype(np.uint8), cv2.DIST_L2, 5)
    return float((to_ink[outline(mask)] <= near).mean())


def _distance_outside(mask: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Distance from points ``at`` (..., 2) to the mask, pixels (0 inside); points beyond the
    frame count as far as the frame's diagonal."""
    to_mask = distance_outside(mask)
    height, width = mask.shape
    x, y = np.round(at[..., 0]).astype(int), np.round(at[..., 1]).astype(int)
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    far = np.full(at.shape[:-1], float(np.hypot(height, width)))
    far[inside] = to_mask[y[inside], x[inside]]
    return far


def knot(ink: np.ndarray, weights: np.ndarray, mask: np.ndarray, size: float) -> float:
    """Share of the ink on the object that lies in the densest ``DENSEST`` of its area, the
    ink's density being the arc length blurred by ``KNOT_BLUR`` x the object's size: about
    ``DENSEST`` for ink spread evenly, near 1 for a knot."""
    import cv2

    height, width = mask.shape
    x, y = np.round(ink[:, 0]).astype(int), np.round(ink[:, 1]).astype(int)
    keep = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    density = np.zeros(mask.shape, np.float32)
    np.add.at(density, (y[keep], x[keep]), weights[keep])
    density = cv2.GaussianBlur(density, (0, 0), KNOT_BLUR * size)[mask]
    if density.sum() <= 0:
        return 0.0
    top = max(1, int(np.ceil(DENSEST * len(density))))
    return float(np.sort(density)[::-1][:top].sum() / density.sum())


def crossings(points: np.ndarray) -> int:
    """Crossings between the (S, K, 2) polylines' segments, a stroke's own included
    (neighbouring segments of one stroke, which share an end, are not compared); a stroke
    that only starts or ends on another does not cross it."""
    start = points[:, :-1].reshape(-1, 2)
    end = points[:, 1:].reshape(-1, 2)
    stroke = np.repeat(np.arange(len(points)), points.shape[1] - 1)
    position = np.tile(np.arange(points.shape[1] - 1), len(points))
    i, j = np.triu_indices(len(start), k=1)
    apart = (stroke[i] != stroke[j]) | (np.abs(position[i] - position[j]) > 1)
    i, j = i[apart], j[apart]

    # Segments are half-open (their end belongs to the next one), so a crossing through a
    # sample point is counted once: parameters t, s in [0, 1) on both segments.
    a, b, c, d = start[i], end[i], start[j], end[j]
    ab, cd, ac = b - a, d - c, c - a
    denominator = ab[:, 0] * cd[:, 1] - ab[:, 1] * cd[:, 0]
    parallel = np.abs(denominator) < 1e-12
    denominator = np.where(parallel, 1.0, denominator)
    t = (ac[:, 0] * cd[:, 1] - ac[:, 1] * cd[:, 0]) / denominator
    s = (ac[:, 0] * ab[:, 1] - ac[:, 1] * ab[:, 0]) / denominator
    crossing = ~parallel & (t >= 0) & (t < 1) & (s >= 0) & (s < 1)
    # A stroke that starts on another (a joint, a T) touches it without crossing.
    crossing &= ~((t < 1e-9) & (position[i] == 0)) & ~((s < 1e-9) & (position[j] == 0))
    return int(crossing.sum())
