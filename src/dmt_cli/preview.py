"""Drawing tracks or masks over their video: a quick visual check people trust more than
numbers (``dmt track --preview``, ``dmt mask --preview``)."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from dmt_core.data.atomic import atomic_path
from dmt_core.data.tracks import Tracks
from dmt_core.data.video import Video
from dmt_core.errors import DmtError
from dmt_core.progress import ProgressCallback, ProgressStage

TRAIL = 8  # frames of history drawn behind each point


def write_track_preview(
    video: Video,
    tracks: Tracks,
    path: str | os.PathLike[str],
    force: bool = False,
    progress: ProgressCallback | None = None,
) -> Path:
    """Write an mp4 of ``video`` with each visible track drawn as a dot and a short trail.

    Row t of the tracks is drawn on its own video frame (``tracks.video_frames[t]``), in video
    pixels whatever frame the tracks are stored in. Colours follow the point's index, so one
    point keeps its colour throughout.
    """
    import cv2

    frames = tracks.video_frames
    positions, visible = tracks.video_positions(frames, video.size)

    count = tracks.num_points
    hues = (np.arange(count) * 179 / max(1, count)).astype(np.uint8)
    palette = cv2.cvtColor(
        np.stack([hues, np.full(count, 255, np.uint8), np.full(count, 255, np.uint8)], -1)[None],
        cv2.COLOR_HSV2BGR,
    )[0]
    width, height = video.size
    radius = max(1, round(min(width, height) / 200))
    with (
        _mp4(path, video, force) as writer,
        ProgressStage(progress, "preview", total=tracks.num_frames) as stage,
    ):
        for t in range(tracks.num_frames):
            frame = cv2.cvtColor(video.frame(int(frames[t])), cv2.COLOR_RGB2BGR)
            for back in range(max(0, t - TRAIL), t):
                both = visible[back] & visible[back + 1]
                for n in np.flatnonzero(both):
                    a = tuple(np.round(positions[back, n]).astype(int))
                    b = tuple(np.round(positions[back + 1, n]).astype(int))
                    cv2.line(frame, a, b, palette[n].tolist(), 1, cv2.LINE_AA)
            for n in np.flatnonzero(visible[t]):
                centre = tuple(np.round(positions[t, n]).astype(int))
                cv2.circle(frame, centre, radius, palette[n].tolist(), -1, cv2.LINE_AA)
            writer.write(frame)
            stage.advance()
    return Path(path)


#: The tint (BGR) and its weight over the object in a mask preview, and the outline's colour.
MASK_TINT, TINT_WEIGHT, OUTLINE = (255, 96, 0), 0.45, (0, 255, 255)


def write_mask_preview(
    video: Video,
    masks: np.ndarray,
    first_frame: int,
    path: str | os.PathLike[str],
    force: bool = False,
    progress: ProgressCallback | None = None,
) -> Path:
    """Write an mp4 of ``video`` from ``first_frame`` on with the (T, H, W) bool ``masks``
    drawn over it: the object tinted, its outline drawn, the frame number in a corner."""
    import cv2

    with (
        _mp4(path, video, force) as writer,
        ProgressStage(progress, "preview", total=len(masks)) as stage,
    ):
        for t, mask in enumerate(masks):
            frame = cv2.cvtColor(video.frame(first_frame + t), cv2.COLOR_RGB2BGR)
            tinted = frame.astype(np.float32)
            tinted[mask] = (1 - TINT_WEIGHT) * tinted[mask] + TINT_WEIGHT * np.array(MASK_TINT)
            frame = tinted.round().astype(np.uint8)
            outline, _ = cv2.findContours(
                mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE
            )
            cv2.drawContours(frame, outline, -1, OUTLINE, 1, cv2.LINE_AA)
            label = f"frame {first_frame + t}"
            cv2.putText(frame, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, OUTLINE, 1)
            writer.write(frame)
            stage.advance()
    return Path(path)


@contextlib.contextmanager
def _mp4(path: str | os.PathLike[str], video: Video, force: bool) -> Iterator[Any]:
    """An OpenCV writer of an mp4 at ``video``'s rate and size, written atomically to ``path``."""
    import cv2

    width, height = video.size
    with atomic_path(path, force=force, keep_suffix=True) as temp:
        fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]  # not in the stubs
        writer = cv2.VideoWriter(str(temp), fourcc, video.fps, (width, height))
        if not writer.isOpened():
            raise DmtError(f"cannot write preview {str(path)!r}: OpenCV has no mp4v encoder here")
        try:
            yield writer
        finally:
            writer.release()
