"""Stroke initialisation (paper 4.2): a motion-aware density map, strokes on sampled tracks,
and trajectories fitted to those tracks."""

from __future__ import annotations

import numpy as np

from dmt_core.errors import InputError
from dmt_core.tracks import Tracks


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
    seen = tracks.visible.any(axis=0)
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


#: Weight of a filled-in sample (where the track is lost) against a tracked one in the fit.
FILLED_WEIGHT = 0.05


def filled_paths(tracks: Tracks, chosen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The chosen tracks with their lost stretches filled (linearly between tracked frames,
    held before the first and after the last) and per-sample weights: 1 where tracked,
    ``FILLED_WEIGHT`` where filled. Without the fill, a high-degree fit swings far outside the
    canvas over the stretches where a track is lost (seen: -4e4 px on DAVIS dog)."""
    frames = np.arange(tracks.num_frames)
    path = np.empty((tracks.num_frames, len(chosen), 2))
    for column, track in enumerate(chosen):
        seen = tracks.visible[:, track]
        for axis in range(2):
            path[:, column, axis] = np.interp(
                frames, frames[seen], tracks.positions[seen, track, axis]
            )
    trust = np.where(tracks.visible[:, chosen], 1.0, FILLED_WEIGHT)
    return path, trust


def initial_coefficients(
    tracks: Tracks, chosen: np.ndarray, offsets: np.ndarray, degree: int, basis: str
) -> np.ndarray:
    """Trajectory coefficients (S, P, n + 1, 2): each control point follows its stroke's track
    (lost stretches filled, see :func:`filled_paths`) plus its offset, by the default fitter."""
    import torch

    from dmt_core.trajectory import fit

    t = torch.linspace(0, 1, tracks.num_frames, dtype=torch.float64)
    path, trust = filled_paths(tracks, chosen)  # (T, S, 2), (T, S)
    samples = path.transpose(1, 0, 2)[:, None] + offsets[:, :, None]  # (S, P, T, 2)
    weights = np.broadcast_to(trust.T[:, None], samples.shape[:3]).copy()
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
