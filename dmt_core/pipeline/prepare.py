"""Turning a clip into the canvas the optimisation works on: frames on white, masks, tracks."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dmt_core.errors import InputError
from dmt_core.progress import ProgressCallback
from dmt_core.tracks import Tracks
from dmt_core.video import Video

CROP_MARGIN = 0.1


@dataclass(frozen=True)
class Canvas:
    """The clip as the optimisation sees it.

    Attributes:
        frames: (T, S, S, 3) uint8, background removed (white outside the masks).
        masks: (T, S, S) bool.
        tracks: tracks in canvas pixels, T frames, size (S, S).
        fps: frames per second of the selected frames (the video's divided by the stride).
        box: (x0, y0, side) of the square of the video the canvas shows, video pixels.
        indices: (T,) the video frame of each canvas frame.
    """

    frames: np.ndarray
    masks: np.ndarray
    tracks: Tracks
    fps: float
    box: tuple[float, float, float]
    indices: np.ndarray


def select_frames(video: Video, start: int, stop: int | None, stride: int) -> np.ndarray:
    end = len(video) if stop is None else min(stop, len(video))
    indices = np.arange(start, end, stride)
    if len(indices) < 2:
        raise InputError(
            f"frames {start}:{'' if stop is None else stop} with stride {stride} select "
            f"{len(indices)} frame(s) of "
            f"{str(video.path)!r}; a sketch animation needs at least 2"
        )
    return indices


def square_box(masks: np.ndarray, size: tuple[int, int], crop: str) -> tuple[float, float, float]:
    """(x0, y0, side) of the square shown: around the masks' union (``object``) or the whole
    frame letterboxed (``none``)."""
    width, height = size
    if crop == "object" and masks.any():
        ys, xs = np.nonzero(masks.any(axis=0))
        side = max(xs.max() - xs.min() + 1, ys.max() - ys.min() + 1) * (1 + 2 * CROP_MARGIN)
        cx, cy = (xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2
        return float(cx - side / 2 + 0.5), float(cy - side / 2 + 0.5), float(side)
    side = float(max(width, height))
    return (width - side) / 2, (height - side) / 2, side


def warp(
    image: np.ndarray, box: tuple[float, float, float], size: int, nearest: bool = False
) -> np.ndarray:
    """The square ``box`` of ``image`` resampled to ``size`` x ``size`` (white outside)."""
    import cv2

    x0, y0, side = box
    scale = size / side
    matrix = np.array(
        [[scale, 0, -x0 * scale + 0.5 * scale - 0.5], [0, scale, -y0 * scale + 0.5 * scale - 0.5]]
    )
    interpolation = (
        cv2.INTER_NEAREST if nearest else cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    )
    border = 0 if image.ndim == 2 else (255, 255, 255)
    return cv2.warpAffine(image, matrix, (size, size), flags=interpolation, borderValue=border)


def to_canvas(points: np.ndarray, box: tuple[float, float, float], size: int) -> np.ndarray:
    """Video pixels -> canvas pixels (both with pixel centres at integers)."""
    x0, y0, side = box
    scale = size / side
    return (points - np.array([x0, y0]) + 0.5) * scale - 0.5


def tracks_on_canvas(
    tracks: Tracks, indices: np.ndarray, box: tuple[float, float, float], size: int
) -> tuple[np.ndarray, np.ndarray]:
    """Video-pixel tracks at the video frames ``indices`` -> canvas positions (F, N, 2) float32
    and visibility (F, N): visible where the tracks say so and on the canvas."""
    positions = to_canvas(tracks.positions[indices].astype(np.float64), box, size).astype(
        np.float32
    )
    inside = ((positions >= -0.5) & (positions <= size - 0.5)).all(-1)
    return positions, tracks.visible[indices] & inside


def prepare(
    video: Video,
    masker: Any,
    tracker: Any,
    tracks: Tracks | None,
    config: Any,
    progress: ProgressCallback | None = None,
) -> Canvas:
    """Masks, tracks and canvas frames for the configured frame range."""
    indices = select_frames(video, config.frames[0], config.frames[1], config.stride)
    all_masks = masker.masks(video, progress=progress)
    masks = all_masks[indices]
    if tracks is None:
        tracks = tracker.track(video, masks=all_masks, progress=progress)
    if tracks.num_frames != len(video):
        raise InputError(
            f"tracks cover {tracks.num_frames} frames but the video has {len(video)}; "
            "give tracks of the whole clip"
        )
    box = square_box(masks, video.size, config.crop)
    size = config.size
    frames = np.empty((len(indices), size, size, 3), np.uint8)
    canvas_masks = np.empty((len(indices), size, size), bool)
    for k, index in enumerate(indices):
        frame = np.where(all_masks[index][..., None], video.frame(int(index)), 255).astype(np.uint8)
        frames[k] = warp(frame, box, size)
        canvas_masks[k] = warp(all_masks[index].astype(np.uint8), box, size, nearest=True) > 0
    positions, visible = tracks_on_canvas(tracks, indices, box, size)
    fps = (config.fps or video.fps) / config.stride
    canvas_tracks = Tracks(
        np.where(visible[..., None], positions, np.nan), visible, fps, (size, size)
    )
    return Canvas(frames, canvas_masks, canvas_tracks, fps, box, indices)
