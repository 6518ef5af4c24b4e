"""What a click says beyond its own pixel: the region around it that looks like it.

A click deepest in a wrong region of the mask (the swan's reflection, a missed leg) speaks for
that whole region, not for a disc around it. The region is the geodesic ball around the click
in the frame: pixels reached from it within ``reach`` px of path, where crossing a colour edge
costs ``EDGE_COST`` px per unit of colour difference (CIE Lab), so the ball fills the clicked
part and stops at its outline. Where the balls of clicks of both signs meet, each pixel goes to
the nearer click.
"""

from __future__ import annotations

import numpy as np

#: Path cost (px) of one unit of CIE Lab colour difference between neighbouring pixels: a
#: strong edge (a difference of 20 or more) is as far as a ball of ``reach`` goes.
EDGE_COST = 1.0


def pixel_graph(image: np.ndarray):
    """The (H W) x (H W) sparse graph of an (H, W, 3) uint8 RGB image's 4-neighbours, each step
    costing 1 px plus ``EDGE_COST`` x the two pixels' Lab colour difference."""
    import cv2
    from scipy.sparse import coo_matrix

    height, width = image.shape[:2]
    lab = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2Lab).astype(np.float32)
    lab[..., 0] *= 100 / 255  # OpenCV's 8-bit L is 0..255; a and b are already Lab units
    index = np.arange(height * width).reshape(height, width)
    across = np.linalg.norm(np.diff(lab, axis=1), axis=-1)  # (H, W - 1): to the right
    down = np.linalg.norm(np.diff(lab, axis=0), axis=-1)  # (H - 1, W): below
    rows = np.concatenate([index[:, :-1].ravel(), index[:-1].ravel()])
    cols = np.concatenate([index[:, 1:].ravel(), index[1:].ravel()])
    costs = 1 + EDGE_COST * np.concatenate([across.ravel(), down.ravel()])
    return coo_matrix((costs, (rows, cols)), shape=(height * width,) * 2).tocsr()


def geodesic_distance(graph, shape: tuple[int, int], seeds: np.ndarray, limit: float) -> np.ndarray:
    """(H, W) float: the least path cost over ``graph`` (:func:`pixel_graph` of an (H, W)
    image) from any of the ``seeds`` ((N, 2) int pixel x, y); inf beyond ``limit``."""
    from scipy.sparse.csgraph import dijkstra

    height, width = shape
    if len(seeds) == 0:
        return np.full(shape, np.inf)
    starts = np.unique(seeds[:, 1] * width + seeds[:, 0])
    found = dijkstra(graph, directed=False, indices=starts, limit=limit, min_only=True)
    return found.reshape(height, width)


def click_regions(
    image: np.ndarray, on: list[tuple[float, float]], off: list[tuple[float, float]], reach: float
) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) bool regions the clicks on the object (``on``) and off it (``off``) speak for:
    each click's geodesic ball of ``reach`` px (see the module), a pixel in balls of both
    signs going to the nearer click. A click's own pixel is always in its region.

    Args:
        image: (H, W, 3) uint8 RGB; on, off: click positions (x, y) in pixels.
    """
    height, width = image.shape[:2]

    def seeds(points: list[tuple[float, float]]) -> np.ndarray:
        xy = np.round(np.asarray(points, np.float64).reshape(-1, 2)).astype(int)
        return np.clip(xy, 0, [width - 1, height - 1])

    graph = pixel_graph(image)
    to_on = geodesic_distance(graph, (height, width), seeds(on), reach)
    to_off = geodesic_distance(graph, (height, width), seeds(off), reach)
    return (to_on <= reach) & (to_on < to_off), (to_off <= reach) & (to_off <= to_on)
