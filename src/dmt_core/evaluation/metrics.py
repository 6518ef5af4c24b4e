"""Quality measures of a sketch animation, as pure functions on arrays (docs/metrics.md).

Units: canvas pixels and frames of the animation's own frame rate; ink images are float in
[0, 1] with 1 = white paper.
"""

from __future__ import annotations

import numpy as np

from dmt_core.shape_checks import check_shape

#: Distance within which a stroke pixel counts as lying on an edge (edge_precision), pixels.
ON_EDGE_PX = 3.0


def jitter(points: np.ndarray) -> tuple[float, float]:
    """Mean and 95th percentile of |p(t+1) - 2 p(t) + p(t-1)| over every sampled point and
    frame, px / frame^2; zero for fewer than three frames. ``points``: (T, S, K, 2)."""
    check_shape(points, ("T", "S", "K", 2), "points")
    if points.shape[0] < 3:
        return 0.0, 0.0
    second = np.linalg.norm(points[2:] - 2 * points[1:-1] + points[:-2], axis=-1)
    return float(second.mean()), float(np.percentile(second, 95))


def popping(points: np.ndarray) -> float:
    """The largest single-frame jump of any sampled point, |p(t+1) - p(t)|, px."""
    check_shape(points, ("T", "S", "K", 2), "points")
    if points.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points, axis=0), axis=-1).max())


def seam(control_points: np.ndarray) -> tuple[float, float]:
    """What a player looping the frames shows at the seam: the largest control-point move
    from the last frame to the first, px, and that move against the median frame step (each
    step's largest control-point move). ``control_points``: (T, S, P, 2); (0, 0) for fewer
    than two frames, and a ratio of 0 where nothing moves."""
    check_shape(control_points, ("T", "S", "P", 2), "control_points")
    if control_points.shape[0] < 2:
        return 0.0, 0.0
    moves = np.linalg.norm(np.diff(control_points, axis=0), axis=-1)
    steps = moves.reshape(len(moves), -1).max(axis=1)
    jump = float(np.linalg.norm(control_points[0] - control_points[-1], axis=-1).max())
    typical = float(np.median(steps))
    return jump, jump / typical if typical > 0 else 0.0


def nearest_tracks(
    points: np.ndarray, positions: np.ndarray, usable: np.ndarray, k: int | None = None
) -> np.ndarray | None:
    """For each of the (M, 2) ``points``, the index of the nearest track among the ``usable``
    (N,) ones at ``positions`` (N, 2): (M,); with ``k``, of the ``k`` nearest (fewer where
    fewer are usable): (M, k). None when none is usable."""
    from scipy.spatial import cKDTree

    seen = np.flatnonzero(usable)
    if len(seen) == 0:
        return None
    if k is None:
        _, nearest = cKDTree(positions[seen]).query(points)
        return seen[nearest]
    k = min(k, len(seen))
    _, nearest = cKDTree(positions[seen]).query(points, k=k)
    return seen[np.asarray(nearest).reshape(len(points), k)]


#: Tracks whose median motion is a stroke point's reference motion in ``popping_compensated``:
#: enough that one wrong track, or a few of a neighbouring part, do not set it.
POP_NEIGHBOURS = 8
#: The percentile of (frame pair, stroke) jumps ``popping_compensated`` reports ("higher": an
#: observed value): high enough to see strokes that pop, robust to a few odd ones.
POP_PERCENTILE = 99


def popping_compensated(points: np.ndarray, positions: np.ndarray, visible: np.ndarray) -> float:
    """How far strokes jump off the object's motion between two frames, px, robustly: for each
    frame pair t and stroke s, the median over its points k of |(p(t+1) - p(t)) - m(t)|, m the
    median motion of the ``POP_NEIGHBOURS`` tracks nearest p(t) among those visible at both t
    and t + 1; then the ``POP_PERCENTILE``-th percentile over (t, s). A point between two parts
    moving apart, or one wrong track, sets neither the reference motion nor the stroke's jump.
    ``points`` (T, S, K, 2); tracks (T, N, 2) / (T, N) on the same frames and canvas. NaN when
    no frame pair has a track visible at both ends."""
    bound = check_shape(points, ("T", "S", "K", 2), "points")
    check_shape(positions, (bound["T"], "N", 2), "track positions")
    check_shape(visible, (bound["T"], positions.shape[1]), "track visibility")
    jumps = []
    for t in range(bound["T"] - 1):
        motion = _median_neighbour_motion(
            points[t].reshape(-1, 2), positions[t : t + 2], visible[t] & visible[t + 1]
        )
        if motion is None:
            continue
        off = np.linalg.norm(points[t + 1] - points[t] - motion.reshape(points[t].shape), axis=-1)
        jumps.append(np.median(off, axis=-1))  # (S,)
    if not jumps:
        return float("nan")
    return float(np.percentile(np.concatenate(jumps), POP_PERCENTILE, method="higher"))


def _median_neighbour_motion(
    points: np.ndarray, pair: np.ndarray, usable: np.ndarray
) -> np.ndarray | None:
    """(M, 2) the median motion, from ``pair[0]`` to ``pair[1]`` ((2, N, 2) track positions),
    of the nearest ``POP_NEIGHBOURS`` ``usable`` tracks to each of the (M, 2) ``points``."""
    nearest = nearest_tracks(points, pair[0], usable, k=POP_NEIGHBOURS)
    if nearest is None:
        return None
    return np.median(pair[1, nearest] - pair[0, nearest], axis=1)


def flicker(ink: np.ndarray) -> float:
    """Mean absolute difference of consecutive rendered frames, (T, H, W) in [0, 1]."""
    check_shape(ink, ("T", "H", "W"), "ink")
    if ink.shape[0] < 2:
        return 0.0
    return float(np.abs(np.diff(ink, axis=0)).mean())


def motion_field(before: np.ndarray, after: np.ndarray, size: tuple[int, int]) -> np.ndarray | None:
    """Dense displacement (H, W, 2) at the later frame's pixels from scattered track points
    seen at both frames (N, 2) each: piecewise linear inside their hull, nearest outside; None
    with fewer than 4 points."""
    from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator
    from scipy.spatial import QhullError

    if len(after) < 4:
        return None
    height, width = size
    grid = np.stack(np.meshgrid(np.arange(width), np.arange(height)), axis=-1).reshape(-1, 2)
    motion = after - before
    try:
        linear = LinearNDInterpolator(after, motion)(grid)
    except QhullError:  # degenerate (collinear) points: qhull refuses; nearest still works
        linear = np.full((len(grid), 2), np.nan)
    missing = np.isnan(linear).any(-1)
    if missing.any():
        linear[missing] = NearestNDInterpolator(after, motion)(grid[missing])
    return linear.reshape(height, width, 2)


def compensated_flicker(ink: np.ndarray, positions: np.ndarray, visible: np.ndarray) -> float:
    """Flicker after moving each frame by the video's own motion: frame t warped to t + 1 with
    the displacement the tracks (T, N, 2) / (T, N) show, then compared with frame t + 1. What is
    left is change the video's motion does not explain."""
    import cv2

    check_shape(ink, ("T", "H", "W"), "ink")
    if ink.shape[0] < 2:
        return 0.0
    height, width = ink.shape[1:]
    grid = np.stack(np.meshgrid(np.arange(width), np.arange(height)), axis=-1).astype(np.float32)
    differences = []
    for t in range(ink.shape[0] - 1):
        both = visible[t] & visible[t + 1]
        field = motion_field(positions[t, both], positions[t + 1, both], (height, width))
        moved = ink[t]
        if field is not None:
            source = grid - field.astype(np.float32)
            moved = cv2.remap(
                ink[t].astype(np.float32),
                source[..., 0],
                source[..., 1],
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=1.0,
            )
        differences.append(np.abs(ink[t + 1] - moved).mean())
    return float(np.mean(differences))


def track_error(
    points: np.ndarray,
    positions: np.ndarray,
    visible: np.ndarray,
    frames: np.ndarray | None = None,
) -> float:
    """The consistency error of strokes against tracks, px: a stroke point p at frame i should
    move like its nearest visible track point N: T(p, i, t) = p - N(i) + N(t). Mean |p(t) -
    T(p, i, t)| over source frames i in ``frames`` (default all), every other frame t and every
    point whose nearest track is visible at t. ``points`` (T, S, K, 2); tracks (T, N, 2) / (T, N)
    on the same frames and canvas. NaN when no pair qualifies."""
    bound = check_shape(points, ("T", "S", "K", 2), "points")
    check_shape(positions, (bound["T"], "N", 2), "track positions")
    count = bound["T"]
    frames = np.arange(count) if frames is None else np.asarray(frames)
    total, pairs = 0.0, 0
    flat = points.reshape(count, -1, 2)
    for i in frames:
        anchor = nearest_tracks(flat[i], positions[i], visible[i])  # (M,)
        if anchor is None:
            continue
        offset = flat[i] - positions[i, anchor]
        for t in range(count):
            if t == i:
                continue
            ok = visible[t, anchor]
            if not ok.any():
                continue
            predicted = offset[ok] + positions[t, anchor[ok]]
            total += float(np.linalg.norm(flat[t, ok] - predicted, axis=-1).sum())
            pairs += int(ok.sum())
    return total / pairs if pairs else float("nan")


def edge_fidelity(ink: np.ndarray, edges: np.ndarray) -> tuple[float, float]:
    """(symmetric chamfer distance, share of ink within ON_EDGE_PX of an edge) between one
    frame's ink mask and edge mask, both (H, W) bool. The chamfer is the mean of the two
    directed mean distances, px; NaN where either mask is empty."""
    import cv2

    if not ink.any() or not edges.any():
        return float("nan"), float("nan")
    to_edge = cv2.distanceTransform((~edges).astype(np.uint8), cv2.DIST_L2, 5)
    to_ink = cv2.distanceTransform((~ink).astype(np.uint8), cv2.DIST_L2, 5)
    chamfer = 0.5 * (float(to_edge[ink].mean()) + float(to_ink[edges].mean()))
    return chamfer, float((to_edge[ink] <= ON_EDGE_PX).mean())


def frame_edges(frame: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Canny edges (H, W) bool of an RGB uint8 frame (Gaussian sigma 1.2, thresholds 50 / 150,
    as the encoder benchmark's sketches), kept within 2 px of the object mask when given."""
    import cv2

    grey = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
    edges = cv2.Canny(cv2.GaussianBlur(grey, (5, 5), 1.2), 50, 150) > 0
    if mask is not None:
        near = cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        edges &= near
    return edges
