"""What an offline encoder is shown instead of the photo: the object's shape as a line drawing.

A photo's line energy is strongest on texture (fur, cloth folds, faces), so an encoder that
sees lines pulls strokes into knots there. The shape drawing keeps what a person draws first:
the silhouette's outline, from the mask, and the main structure lines inside it, found after
structure-texture smoothing (opencv-contrib's L0 gradient minimisation, which flattens small
variations into regions and keeps the strong edges between them) and kept only where they
are long against the object. Lines are dark on white paper, as strokes are.
"""

from __future__ import annotations

import numpy as np

#: The L0 smoothing's weight (Xu et al. 2011, opencv-contrib): how many gradients it keeps.
#: Enough that fur-like texture is flattened while a band across the object keeps both its
#: edges (tests/core/pipeline/test_shape_drawing.py holds both; docs/pipeline.md, step 4).
L0_LAMBDA = 0.05
#: Structure lines shorter than this share of the object's size are texture, not structure.
MIN_LINE = 0.12
#: Structure lines closer to the outline than this share of the object's size are the
#: outline's own edge (drawn once, from the mask).
OUTLINE_BAND = 0.03
#: Line thickness in pixels per 224 pixels of canvas.
THICKNESS = 2.0


def distance_outside(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool mask -> (H, W) float32: each pixel's distance to the mask, pixels (0 on
    it; an empty mask gives 0 everywhere, nowhere to be drawn towards)."""
    import cv2

    if not mask.any():
        return np.zeros(mask.shape, np.float32)
    return cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)


def object_size(mask: np.ndarray) -> float:
    """The longer side of the (H, W) mask's box, pixels (1 for an empty mask)."""
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return 1.0
    return float(max(np.ptp(xs), np.ptp(ys)) + 1)


def outline_polylines(mask: np.ndarray) -> list[np.ndarray]:
    """The mask's outlines (outer and holes) as (M, 2) float pixel polylines, longest first:
    closed ones end on their first point; where an outline runs along the frame's edge (the
    object cut off by the canvas, or a mask of the whole frame) that stretch is left out, so
    the frame's edge is never drawn. Parts under 1% of the mask's area are left out."""
    import cv2

    found, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    least = 0.01 * mask.sum()
    height, width = mask.shape
    lines = []
    for contour in (c[:, 0] for c in found if cv2.contourArea(c) >= least):
        edge = (contour[:, 0] <= 0) | (contour[:, 0] >= width - 1)
        edge |= (contour[:, 1] <= 0) | (contour[:, 1] >= height - 1)
        if not edge.any():
            lines.append(np.vstack([contour, contour[:1]]).astype(np.float64))
            continue
        start = int(np.flatnonzero(edge)[0])  # walk from an edge point: runs do not wrap
        rolled, off = np.roll(contour, -start, axis=0), np.roll(edge, -start)
        cuts = np.flatnonzero(np.diff(off.astype(int)) != 0) + 1
        runs = np.split(np.arange(len(rolled)), cuts)
        lines += [rolled[r].astype(np.float64) for r in runs if not off[r[0]] and len(r) > 1]
    return sorted(lines, key=len, reverse=True)


def structure_lines(frame: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: edges of the texture-smoothed frame inside the object, long lines only."""
    import cv2

    size = object_size(mask)
    smooth = cv2.ximgproc.l0Smooth(frame, None, L0_LAMBDA, 2.0)
    grey = cv2.cvtColor(smooth, cv2.COLOR_RGB2GRAY)
    edges = cv2.Canny(grey, 40, 120) > 0
    band = max(1, round(OUTLINE_BAND * size))
    inner = cv2.erode(mask.astype(np.uint8), np.ones((2 * band + 1,) * 2, np.uint8)) > 0
    edges &= inner
    _, labels, stats, _ = cv2.connectedComponentsWithStats(edges.astype(np.uint8), 8)
    extent = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    long = extent >= MIN_LINE * size
    long[0] = False  # the background label
    return long[labels]


def shape_drawing(frame: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: the outline of ``mask`` (H, W) bool and the structure lines of
    ``frame`` (H, W, 3) uint8 RGB inside it, dark on white; white where the mask is empty."""
    import cv2

    drawing = np.full(mask.shape, 255, np.uint8)
    if not mask.any():
        return np.repeat(drawing[..., None], 3, axis=2)
    thickness = max(1, round(THICKNESS * mask.shape[0] / 224))
    lines = structure_lines(frame, mask)
    if thickness > 1:
        lines = cv2.dilate(lines.astype(np.uint8), np.ones((thickness,) * 2, np.uint8)) > 0
    drawing[lines] = 0
    outlines = [np.round(c).astype(np.int32) for c in outline_polylines(mask)]
    cv2.polylines(drawing, outlines, False, 0, thickness=thickness, lineType=cv2.LINE_AA)
    return np.repeat(drawing[..., None], 3, axis=2)
