"""The shape measures (docs/metrics.md, "Shape") on drawings whose answers are known: a disc's
outline, a knot, a stick figure, a tangle, a dot; and in `dmt eval`."""

from __future__ import annotations

import numpy as np
import pytest

from dmt_core.evaluation import shape
from dmt_core.motion.bezier import stroke_samples

SIZE = 200
#: The cubic Bezier handle length that draws a quarter circle (error under 0.03% of r).
KAPPA = 0.5522847498


def disc(radius: float, centre: tuple[float, float] = (100.0, 100.0)) -> np.ndarray:
    y, x = np.mgrid[:SIZE, :SIZE]
    return (x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= radius**2


def circle_strokes(radius: float, centre=(100.0, 100.0)) -> np.ndarray:
    """(4, 4, 2): four cubics, each a quarter of the circle."""
    cx, cy = centre
    quarters = []
    for k in range(4):
        a, b = k * np.pi / 2, (k + 1) * np.pi / 2
        p0 = np.array([np.cos(a), np.sin(a)])
        p3 = np.array([np.cos(b), np.sin(b)])
        p1 = p0 + KAPPA * np.array([-np.sin(a), np.cos(a)])
        p2 = p3 - KAPPA * np.array([-np.sin(b), np.cos(b)])
        quarters.append(np.stack([p0, p1, p2, p3]) * radius + [cx, cy])
    return np.stack(quarters)


def segment(a, b) -> np.ndarray:
    """(4, 2): a straight cubic from a to b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.stack([a + (b - a) * u for u in (0, 1 / 3, 2 / 3, 1)])


def scores(strokes: np.ndarray, mask: np.ndarray, width: float = 2.0) -> shape.ShapeScores:
    """One frame's measures of (S, 4, 2) strokes."""
    points = stroke_samples(strokes[None], per_segment=32)
    found = shape.shape_scores(points, np.full(points.shape[:2], width), mask[None])
    assert found is not None
    return found


def stick_figure() -> tuple[np.ndarray, np.ndarray]:
    """(mask, strokes): a figure of thick limbs (head, body, arms, legs), drawn down their
    middles."""
    import cv2

    bones = [
        ((100, 60), (100, 120)),
        ((100, 75), (65, 100)),
        ((100, 75), (135, 100)),
        ((100, 120), (75, 170)),
        ((100, 120), (125, 170)),
    ]
    mask = np.zeros((SIZE, SIZE), np.uint8)
    for a, b in bones:
        cv2.line(mask, a, b, 1, thickness=12)
    cv2.circle(mask, (100, 45), 15, 1, thickness=-1)
    strokes = np.stack([segment(a, b) for a, b in bones] + list(circle_strokes(15, (100, 45))))
    return mask > 0, strokes


def test_a_disc_drawn_by_its_outline() -> None:
    found = scores(circle_strokes(60), disc(60))
    # The outline's covariance is r^2 / 2 per axis, the disc's r^2 / 4: sqrt(det ratio) = 2.
    assert found.spread == pytest.approx(2.0, rel=0.03)
    assert found.outline_coverage == pytest.approx(1.0)
    assert found.ink_outside == 0.0 and found.reaching == 0.0
    assert found.crossings == 0.0 and found.dots == 0
    # An outline puts its ink in a ring: the densest tenth of the disc holds a fair share of
    # it, far from a knot's (below).
    assert found.knot < 0.5


def test_a_knot_is_small_dense_and_draws_no_outline() -> None:
    rng = np.random.default_rng(0)
    knot = np.stack([segment(a, b) for a, b in rng.uniform(95, 105, size=(16, 2, 2))])
    found = scores(knot, disc(60))
    assert found.spread < 0.05
    assert found.outline_coverage == 0.0
    assert found.knot > 0.95
    assert found.crossings > 1.0  # random short lines in a 10 px ball cross each other
    spread_out = scores(circle_strokes(60), disc(60))
    assert found.knot > 2 * spread_out.knot


def test_a_stick_figure_stays_inside_and_does_not_cross() -> None:
    mask, strokes = stick_figure()
    found = scores(strokes, mask)
    assert found.ink_outside == 0.0 and found.reaching == 0.0
    assert found.crossings == 0.0 and found.dots == 0
    assert 0.5 < found.spread < 1.5  # ink down the limbs spreads like the limbs' area
    # Limbs 12 px wide: their middle lines are 6 px from their outlines, beyond 3% of the
    # 140 px figure (4.2 px), so only the head's circle, drawn on its outline, covers any.
    head = shape.outline(stick_figure()[0]) & disc(16.5, (100, 45)) & ~disc(13.5, (100, 45))
    share = head.sum() / shape.outline(mask).sum()
    assert found.outline_coverage == pytest.approx(share, abs=0.05)


def test_a_tangle_crosses_and_reaches_out() -> None:
    across = [segment((20, y), (180, y)) for y in (70, 90, 110, 130)]
    down = [segment((x, 20), (x, 180)) for x in (70, 90, 110, 130)]
    found = scores(np.stack(across + down), disc(50))
    assert found.crossings == 2.0  # a 4 x 4 grid: 16 crossings of 8 strokes
    assert found.reaching == 1.0  # each 160 px line has at most 98 px inside the disc
    # Outside: (160 - 80) / 160 of the outer lines, (160 - 98) / 160 of the inner ones, less
    # the 3 px near the disc: 0.41 of the ink.
    assert found.ink_outside == pytest.approx(0.41, abs=0.02)


def test_a_dot_is_counted_and_a_line_is_not() -> None:
    mask, strokes = stick_figure()
    dot = segment((100, 90), (100.5, 90.5))[None]  # 0.7 px long, 2 px wide
    found = scores(np.concatenate([strokes, dot]), mask)
    assert found.dots == 1
    # At 25 px wide, strokes under 50 px are dots: the two 43 px arms and the head's four
    # 24 px quarters, not the 60 px body nor the 56 px legs.
    assert scores(strokes, mask, width=25.0).dots == 6


def test_frames_without_a_mask_are_left_out_and_none_without_any() -> None:
    points = stroke_samples(circle_strokes(60)[None].repeat(2, 0))
    widths = np.full(points.shape[:2], 2.0)
    masks = np.stack([disc(60), np.zeros((SIZE, SIZE), bool)])
    assert shape.shape_scores(points, widths, masks) == shape.shape_scores(
        points[:1], widths[:1], masks[:1]
    )
    assert shape.shape_scores(points, widths, np.zeros_like(masks)) is None


def test_scale_free() -> None:
    """The same drawing at twice the resolution scores alike (distances are in object size)."""
    small = scores(circle_strokes(30, (50, 50)), disc(30, (50, 50)))
    large = scores(circle_strokes(60), disc(60))
    assert small.spread == pytest.approx(large.spread, rel=0.05)
    assert small.outline_coverage == pytest.approx(large.outline_coverage, abs=0.02)


def test_shape_checks_shapes() -> None:
    with pytest.raises(ValueError, match="widths"):
        shape.shape_scores(np.zeros((2, 3, 9, 2)), np.zeros((2, 4)), np.zeros((2, 8, 8), bool))
