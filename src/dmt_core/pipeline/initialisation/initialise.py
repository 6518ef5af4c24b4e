"""Stroke initialisation (paper 4.2): a motion-aware density map, strokes on sampled tracks,
and trajectories fitted to those tracks."""

from __future__ import annotations

import numpy as np

from dmt_core.data.tracks import Tracks
from dmt_core.errors import InputError


def xdog(
    image: np.ndarray,
    sigma: float = 0.8,
    k: float = 1.6,
    p: float = 20.0,
    eps: float = 0.0,
    phi: float = 10.0,
) -> np.ndarray:
    """Extended difference of Gaussians (Winnemoeller et al.): (H, W) edge strength in [0, 1]."""
    import cv2

    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255
    fine = cv2.GaussianBlur(grey, (0, 0), sigma)
    coarse = cv2.GaussianBlur(grey, (0, 0), sigma * k)
    sharpened = (1 + p) * fine - p * coarse
    response = np.where(sharpened >= eps, 1.0, 1 + np.tanh(phi * (sharpened - eps)))
    return (1 - np.clip(response, 0, 1)).astype(np.float32)


def motion_weights(tracks: Tracks) -> np.ndarray:
    """V_m(j) = (sum over visible steps of |TRACK_i,j - TRACK_i-1,j|)^(1/2), (N,)."""
    steps = np.linalg.norm(np.diff(tracks.positions, axis=0), axis=-1)
    both = tracks.visible[1:] & tracks.visible[:-1]
    return np.sqrt(np.where(both, np.nan_to_num(steps), 0).sum(axis=0))


def first_positions(tracks: Tracks) -> tuple[np.ndarray, np.ndarray]:
    """Each track's first visible position (N, 2) and whether it has one (N,)."""
    seen = np.asarray(tracks.visible.any(axis=0))
    first = tracks.visible.argmax(axis=0)
    return tracks.positions[first, np.arange(tracks.num_points)], seen


def motion_heatmap(tracks: Tracks, size: int) -> np.ndarray:
    """Per-pixel motion in [0, 1]: V_m interpolated with radial basis functions (scipy)."""
    from scipy.interpolate import RBFInterpolator

    points, seen = first_positions(tracks)
    weights = motion_weights(tracks)[seen]
    points = points[seen].astype(np.float64)
    if len(points) < 3 or np.ptp(weights) == 0:
        return np.full((size, size), 0.5, np.float32)
    coarse = max(8, size // 8)
    grid = (
        np.stack(np.meshgrid(np.arange(coarse), np.arange(coarse)), -1).reshape(-1, 2) + 0.5
    ) * size / coarse - 0.5
    neighbours = min(64, len(points))
    values = RBFInterpolator(
        points, weights, neighbors=neighbours, smoothing=1.0, kernel="thin_plate_spline"
    )(grid)
    import cv2

    heat = cv2.resize(
        values.reshape(coarse, coarse).astype(np.float32),
        (size, size),
        interpolation=cv2.INTER_LINEAR,
    )
    low, high = float(heat.min()), float(heat.max())
    return ((heat - low) / (high - low + 1e-12)).astype(np.float32)


def density_map(
    frame: np.ndarray, saliency: np.ndarray, motion: np.ndarray, mask: np.ndarray, b: float
) -> np.ndarray:
    """M = XDoG x ((1 - b) saliency + b motion), kept on the object, normalised to sum 1."""
    density = xdog(frame) * ((1 - b) * saliency + b * motion) * mask
    if density.sum() <= 0:
        density = mask.astype(np.float32) + 1e-6
    return density / density.sum()


def initial_strokes(
    tracks: Tracks,
    density: np.ndarray,
    strokes: int,
    rng: np.random.Generator,
    points_per_stroke: int = 4,
    radius: float = 0.05,
) -> tuple[np.ndarray, np.ndarray]:
    """Sample ``strokes`` tracks with probability from ``density`` at their first visible
    position; each stroke's control points start around it (CLIPasso's random walk of
    ``radius`` x canvas). Returns the chosen track indices (S,) and control-point offsets from
    the track (S, P, 2)."""
    size = density.shape[0]
    points, seen = first_positions(tracks)
    candidates = np.flatnonzero(seen & (tracks.visible.sum(axis=0) >= 2))
    if len(candidates) == 0:
        raise InputError("no track is visible on two frames or more: cannot place strokes")
    at = np.clip(np.round(points[candidates]).astype(int), 0, size - 1)
    weight = density[at[:, 1], at[:, 0]] + 1e-12
    chosen = rng.choice(
        candidates, size=strokes, replace=len(candidates) < strokes, p=weight / weight.sum()
    )
    steps = radius * size * (rng.uniform(size=(strokes, points_per_stroke - 1, 2)) - 0.5)
    offsets = np.concatenate([np.zeros((strokes, 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    offsets -= offsets.mean(axis=1, keepdims=True)
    return chosen, offsets


#: Pieces of line a shape stroke starts on are this share of the lines' length per stroke (a
#: little under 1, so neighbouring strokes do not start on each other's ends).
PIECE_SHARE = 0.8
#: A shape stroke's cubic keeps within this share of the object's size of its piece of line
#: (its piece is shortened until it does): under the 0.03 within which the shape measures
#: count ink as on the outline (measured: docs/pipeline.md, "Sketches that read as the
#: object").
FIT_TOLERANCE = 0.02
#: Shape strokes follow tracks seen on at least this share of the frames: a lost stretch is
#: filled in and drifts, and an outline stroke that follows it ends outside the object
#: (measured: docs/pipeline.md, "Sketches that read as the object").
STEADY_SHARE = 0.8
#: Structure lines are found as the outlines of thin line regions, so each is walked twice:
#: half weight per walk makes their arc length count once.
STRUCTURE_WEIGHT = 0.5


#: Where the spare strokes' pieces lie, a share of the spacing past the strokes': halfway
#: between them (:attr:`~dmt_core.pipeline.optimise.objective.Problem.spares`).
SPARE_SHIFT = 0.5


def shape_strokes(
    tracks: Tracks,
    frame: np.ndarray,
    mask: np.ndarray,
    motion: np.ndarray,
    strokes: int,
    rng: np.random.Generator,
    b: float,
    shifts: tuple[float, ...] = (0.0,),
) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """Strokes laid along the object's shape on the first frame: its outline and structure
    lines (:mod:`dmt_core.pipeline.initialisation.drawing`), one piece of line per stroke, spread
    evenly by arc length weighted ``(1 - b) + b x motion`` (so moving parts get more strokes, as the
    paper's motion-aware density gives them). Each cubic is fitted to its piece; each of its
    control points follows its nearest track. Returns one placement per share of the spacing
    in ``shifts`` that every piece is moved along (``(0.0, SPARE_SHIFT)``: the strokes and
    their spares, the lines found and the spacing drawn once for both): track indices (S, P)
    and offsets from them (S, P, 2); or None where the first frame has no lines (an empty
    mask).

    Args:
        frame: (S, S, 3) uint8 canvas frame; mask: (S, S) bool; motion: (S, S) in [0, 1].
    """
    from dmt_core.pipeline.initialisation.drawing import (
        object_size,
        outline_polylines,
        structure_lines,
    )

    lines = [(line, 1.0) for line in outline_polylines(mask)]
    lines += [(line, STRUCTURE_WEIGHT) for line in _line_walks(structure_lines(frame, mask))]
    lines = [(line, share) for line, share in lines if len(line) >= 4]
    if not lines:
        return None
    length = sum(share * _arc(line)[-1] for line, share in lines)
    piece = PIECE_SHARE * length / strokes
    weighted = [(line, share * ((1 - b) + b * _at(motion, line))) for line, share in lines]
    # At least a pixel: an outline traced on pixels is off any smooth curve by up to ~0.7 px.
    tolerance = max(FIT_TOLERANCE * object_size(mask), 1.0)
    phase = rng.uniform()
    placements = []
    for shift in shifts:
        spots = ((np.arange(strokes) + phase + shift) / strokes) % 1.0
        controls = np.stack(
            [_fitting_cubic(*_sample(weighted, u), piece, tolerance) for u in spots]
        )
        placements.append(_follow_nearest(tracks, controls))
    return placements


def _line_walks(lines: np.ndarray) -> list[np.ndarray]:
    """The outlines of the (H, W) bool line regions, as closed (M, 2) float polylines."""
    import cv2

    found, _ = cv2.findContours(lines.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return [np.vstack([c[:, 0], c[:1, 0]]).astype(np.float64) for c in found]


def _arc(line: np.ndarray) -> np.ndarray:
    """(M,) arc length from the first point of an (M, 2) polyline."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])


def _at(image: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(M,) values of an (H, W) image at the nearest pixels of (M, 2) points."""
    x = np.clip(np.round(points[:, 0]).astype(int), 0, image.shape[1] - 1)
    y = np.clip(np.round(points[:, 1]).astype(int), 0, image.shape[0] - 1)
    return image[y, x]


def _sample(weighted: list[tuple[np.ndarray, np.ndarray]], u: float) -> tuple[np.ndarray, float]:
    """The polyline and the arc length along it at share ``u`` of all lines' weighted length
    (each point's weight (M,) applies to the segment after it)."""
    totals = [
        np.concatenate([[0.0], np.cumsum(w[:-1] * np.diff(_arc(line)))]) for line, w in weighted
    ]
    ends = np.cumsum([t[-1] for t in totals])
    which = min(int(np.searchsorted(ends, u * ends[-1])), len(weighted) - 1)
    within = u * ends[-1] - (ends[which - 1] if which else 0.0)
    line = weighted[which][0]
    return line, float(np.interp(within, totals[which], _arc(line)))


def _fitting_cubic(line: np.ndarray, centre: float, length: float, tolerance: float) -> np.ndarray:
    """(4, 2) the cubic of :func:`_piece_cubic`, its stretch halved (up to 3 times) until the
    cubic keeps within ``tolerance`` px of it: a cubic cannot follow an outline around a leg,
    and its chord across the gap would be ink outside the object."""
    for _ in range(3):
        cubic, deviation = _piece_cubic(line, centre, length)
        if deviation <= tolerance:
            return cubic
        length /= 2
    return _piece_cubic(line, centre, length)[0]


def _piece_cubic(line: np.ndarray, centre: float, length: float) -> tuple[np.ndarray, float]:
    """(4, 2) the cubic Bezier fitted (least squares, arc-length parameters, ends fixed) to
    the stretch of ``line`` of ``length`` around arc length ``centre`` (a closed line wraps),
    and its largest distance (px) from the stretch's points."""
    from dmt_core.motion.canvas_path import bernstein_values

    arc = _arc(line)
    closed = np.allclose(line[0], line[-1])
    half = min(length, arc[-1]) / 2
    at = np.linspace(centre - half, centre + half, 16)
    if closed:
        at = np.mod(at, arc[-1])
    else:
        at = np.clip(at - min(0.0, centre - half) - max(0.0, centre + half - arc[-1]), 0, arc[-1])
    points = np.stack([np.interp(at, arc, line[:, k]) for k in (0, 1)], axis=1)
    basis = bernstein_values(np.linspace(0, 1, len(points)), 3)  # (16, 4): evenly by arc
    ends = basis[:, [0]] * points[0] + basis[:, [3]] * points[-1]
    inner, *_ = np.linalg.lstsq(basis[:, 1:3], points - ends, rcond=None)
    cubic = np.vstack([points[0], inner, points[-1]])
    return cubic, float(np.linalg.norm(basis @ cubic - points, axis=1).max())


def _follow_nearest(tracks: Tracks, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each of the (S, P, 2) control points' nearest track at its first position, and the
    offsets from it: (S, P), (S, P, 2). Tracks seen on ``STEADY_SHARE`` of the frames are
    followed where there are as many as strokes, else any seen on two frames or more."""
    from scipy.spatial import cKDTree

    points, seen = first_positions(tracks)
    frames_seen = tracks.visible.sum(axis=0)
    candidates = np.flatnonzero(seen & (frames_seen >= max(2, STEADY_SHARE * tracks.num_frames)))
    if len(candidates) < len(controls):
        candidates = np.flatnonzero(seen & (frames_seen >= 2))
    if len(candidates) == 0:
        raise InputError("no track is visible on two frames or more: cannot place strokes")
    _, nearest = cKDTree(points[candidates]).query(controls.reshape(-1, 2))
    chosen = candidates[nearest].reshape(controls.shape[:2])
    return chosen, controls - points[chosen]


#: Weight of a filled-in sample (where the track is lost) against a tracked one in the fit.
FILLED_WEIGHT = 0.05
#: The box of :func:`object_frames` that leaves canvas pixels as they are (centre 0, size 1).
NO_BOX = (0.0, 0.0, 1.0)


def object_frames(masks: np.ndarray) -> np.ndarray:
    """(T, H, W) bool masks -> (T, 3) each frame's object box as centre x, y and size (the
    longer side), pixels; frames with an empty mask take the nearest non-empty frame's."""
    from dmt_core.pipeline.canvas.follow import box_sides, object_boxes

    extents, present = object_boxes(masks)
    if not present.any():
        return np.tile(NO_BOX, (len(masks), 1))
    boxes = np.column_stack([(extents[:, :2] + extents[:, 2:]) / 2, box_sides(extents)])
    known = np.flatnonzero(present)
    nearest = known[np.abs(np.arange(len(masks))[:, None] - known).argmin(1)]
    return boxes[nearest]


def filled_paths(
    tracks: Tracks, chosen: np.ndarray, boxes: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The chosen tracks with their lost stretches filled and per-sample weights: 1 where
    tracked, ``FILLED_WEIGHT`` where filled. The fill is linear between tracked frames and
    held before the first and after the last, in the object's box (``boxes``, (T, 3) from
    :func:`object_frames`; None: in canvas pixels), so that a point whose track was lost on a
    moving object moves on with the object rather than staying where it was lost. Without a
    fill, a high-degree fit swings far outside the canvas over the stretches where a track is
    lost (seen: -4e4 px on DAVIS dog)."""
    frames = np.arange(tracks.num_frames)
    if boxes is None:
        boxes = np.tile(NO_BOX, (tracks.num_frames, 1))
    centres, sizes = boxes[:, None, :2], boxes[:, None, 2:]
    relative = (tracks.positions[:, chosen] - centres) / sizes  # (T, C, 2)
    path = np.empty((tracks.num_frames, len(chosen), 2))
    for column, track in enumerate(chosen):
        seen = tracks.visible[:, track]
        for axis in range(2):
            path[:, column, axis] = np.interp(frames, frames[seen], relative[seen, column, axis])
    trust = np.where(tracks.visible[:, chosen], 1.0, FILLED_WEIGHT)
    return centres + path * sizes, trust


def initial_coefficients(
    tracks: Tracks,
    chosen: np.ndarray,
    offsets: np.ndarray,
    degree: int,
    basis: str,
    boxes: np.ndarray | None = None,
) -> np.ndarray:
    """Trajectory coefficients (S, P, n + 1, 2): each control point follows its track
    (``chosen``: one per stroke (S,), or one per control point (S, P); lost stretches filled
    in the object's ``boxes``, see :func:`filled_paths`) plus its offset (S, P, 2), by the
    default fitter."""
    import torch

    from dmt_core.motion.trajectory import fit

    t = torch.linspace(0, 1, tracks.num_frames, dtype=torch.float64)
    per_point = np.broadcast_to(chosen.reshape(len(chosen), -1), offsets.shape[:2])
    path, trust = filled_paths(tracks, per_point.ravel(), boxes)  # (T, S x P, 2), (T, S x P)
    frames = tracks.num_frames
    samples = path.reshape(frames, *offsets.shape).transpose(1, 2, 0, 3) + offsets[:, :, None]
    weights = trust.reshape(frames, *offsets.shape[:2]).transpose(1, 2, 0).copy()
    coefficients = fit(
        t, torch.from_numpy(samples), degree, weights=torch.from_numpy(weights), basis=basis
    )
    return coefficients.numpy()


def stroke_widths(masks: np.ndarray, width_max: float, strokes: int) -> np.ndarray:
    """(T, S) full stroke widths: 2 * W_max * sqrt(mask area / canvas area) * size / 224
    (the paper's W_max is a half-width, as diffvg's, at 224 px)."""
    size = masks.shape[1]
    share = masks.reshape(len(masks), -1).mean(axis=1)
    widths = 2 * width_max * np.sqrt(np.maximum(share, 1e-4)) * size / 224
    return np.repeat(widths[:, None], strokes, axis=1).astype(np.float32)
