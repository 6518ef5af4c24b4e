"""Turning a clip into the canvas the optimisation works on: frames on white, masks, tracks."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dmt_core.data.frames import FrameRange
from dmt_core.data.tracks import Tracks
from dmt_core.data.video import Video
from dmt_core.errors import InputError
from dmt_core.motion.canvas_box import Box, CanvasBox
from dmt_core.motion.canvas_path import CanvasPath
from dmt_core.pipeline.canvas.cycle import find_cycle
from dmt_core.pipeline.canvas.follow import (
    CROP_MARGIN,
    FOLLOW_GAIN,
    box_sides,
    chosen_crop,
    follow_path,
    object_boxes,
)
from dmt_core.pipeline.canvas.mask_checks import REMEDY, MaskProblem, frame_runs, warn_about
from dmt_core.pipeline.settings.run_config import BLIND_SHARE
from dmt_core.progress import ProgressCallback

if TYPE_CHECKING:
    from dmt_core.pipeline.settings.run_config import RunConfig
    from dmt_core.plugin.interfaces import Masker, Tracker

LOG = logging.getLogger("dmt.pipeline")


@dataclass(frozen=True)
class Canvas:
    """The clip as the optimisation sees it.

    Attributes:
        frames: (T, S, S, 3) uint8, background removed (white outside the masks).
        masks: (T, S, S) bool.
        tracks: tracks in canvas pixels, T frames, size (S, S).
        fps: frames per second of the selected frames (the video's divided by the stride).
        path: where the canvas lies in the video over time (fixed, or following the object).
        indices: (T,) the video frame of each canvas frame.
        loop: the frames are one cycle, the last closing it (``--loop``).
        frame_share: the share of the video frame the masks of the frame range cover, over
            all its frames (what the run's note says; run.json ``masks.canvas_share`` is the
            canvas's).
        mask_problems: what the mask checks found (video frame numbers; the run's warnings).
    """

    frames: np.ndarray
    masks: np.ndarray
    tracks: Tracks
    fps: float
    path: CanvasPath
    indices: np.ndarray
    frame_share: float

    loop: bool = False
    mask_problems: tuple[MaskProblem, ...] = ()

    @property
    def played(self) -> np.ndarray:
        """The video frames the animation shows: all of ``indices``, but for a loop the last,
        which closes the cycle (t = 1, shown as the first)."""
        return self.indices[:-1] if self.loop else self.indices

    @property
    def boxes(self) -> np.ndarray:
        """(T, 3) the square (x0, y0, side) of the video each canvas frame shows."""
        return self.path.frame_boxes(len(self.indices))


def select_frames(video: Video, span: FrameRange, stride: int) -> np.ndarray:
    """The video frames a run uses: every ``stride``-th frame of ``span``, at least two."""
    indices = np.asarray(span.indices(len(video), repr(str(video.path))))[::stride]
    if len(indices) < 2:
        raise InputError(
            f"frames {span} with stride {stride} select {len(indices)} frame(s) of "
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


def loop_frames(tracks: Tracks, indices: np.ndarray, video_size: tuple[int, int]) -> np.ndarray:
    """The run's frames ``indices`` up to the one that closes the clip's cycle (its last
    frame where it has none): :func:`dmt_core.pipeline.canvas.cycle.find_cycle`; a note says
    which."""
    positions, visible = tracks.video_positions(indices, video_size)
    cycle = find_cycle(positions, visible)
    LOG.info(cycle.describe(indices))
    return indices[: cycle.end + 1]


def canvas_path(masks: np.ndarray, video_size: tuple[int, int], config: RunConfig) -> CanvasPath:
    """Where the canvas of the run's (T, H, W) masks lies: ``config.crop``'s square, or its
    following path (:func:`dmt_core.pipeline.canvas.follow.chosen_crop`); a note says which, why,
    and how large the object is in it. ``auto`` keeps the fixed square where the following one
    would not make the object larger on the canvas (:data:`FOLLOW_GAIN`)."""
    if config.loop and config.crop == "auto":
        crop, why = "object", "--loop: a loop keeps one square"
    else:
        crop, why = chosen_crop(config.crop, masks)
    fixed = CanvasPath.fixed(square_box(masks, video_size, "object" if crop == "follow" else crop))
    path = fixed
    if crop == "follow":
        path = follow_path(masks, fixed_side=config.basis_for(len(masks)) == "bspline") or fixed
        if path is fixed:
            why += "; it cannot follow: under two frames have a mask"
        elif config.crop == "auto":
            side = float(path.frame_boxes(len(masks))[:, 2].mean())
            if side > FOLLOW_GAIN * fixed.box()[2]:
                path = fixed
                why += (
                    f"; following would not make it larger: its square would average "
                    f"{side / fixed.box()[2]:.2f} of the fixed one's side"
                )
    _note_canvas(path, masks, why)
    return path


def _note_canvas(path: CanvasPath, masks: np.ndarray, why: str) -> None:
    """Say which canvas the run uses, why, and the object's size in it (its box side against
    the canvas side, mean over the frames with a mask)."""
    extents, present = object_boxes(masks)
    fill = ""
    if present.any():
        filled = (box_sides(extents) / path.frame_boxes(len(masks))[:, 2])[present]
        fill = f"; the object's side is {np.mean(filled):.2f} of the canvas's"
    if path.is_fixed:
        LOG.info("canvas: one square for the clip (%s)%s", why, fill)
    else:
        LOG.info("canvas: follows the object, a path of degree %d (%s)%s", path.degree, why, fill)


def warp(image: np.ndarray, box: Box, size: int, nearest: bool = False) -> np.ndarray:
    """The square ``box`` of ``image`` resampled to ``size`` x ``size`` (white outside)."""
    import cv2

    placed = CanvasBox(box, size)
    interpolation = (
        cv2.INTER_NEAREST if nearest else cv2.INTER_AREA if placed.scale < 1 else cv2.INTER_LINEAR
    )
    border = 0 if image.ndim == 2 else (255, 255, 255)
    return cv2.warpAffine(
        image, placed.matrix(), (size, size), flags=interpolation, borderValue=border
    )


def tracks_on_canvas(
    tracks: Tracks, indices: np.ndarray, boxes: np.ndarray, size: int, video_size: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Tracks (any pixel frame and range dmt writes) at the video frames ``indices`` (F,) ->
    canvas positions (F, N, 2) float32 and visibility (F, N): visible where the tracks say so
    and on the canvas, each frame's square ``boxes`` (F, 3). Refuses tracks that do not cover
    ``indices`` (see :meth:`Tracks.video_positions`)."""
    video_positions, visible = tracks.video_positions(indices, video_size)
    placed = CanvasBox(np.asarray(boxes, np.float64)[:, None, :], size)
    positions = placed.to_canvas(video_positions).astype(np.float32)
    inside = ((positions >= -0.5) & (positions <= size - 0.5)).all(-1)
    return positions, visible & inside


#: How far off its frame's mask, as a share of the canvas side, a track still counts as on the
#: object: masks are drawn a pixel or two inside or outside the true outline.
ON_OBJECT_MARGIN = 0.02


def on_object(positions: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """(F, N) whether each track position (F, N, 2) lies on its frame's mask (F, H, W), grown
    by ``ON_OBJECT_MARGIN`` of the side. A tracker follows a point onto the background once
    it drifts (fast motion, a panning camera: on DAVIS parkour half the tracks of frame 0 lie
    off the person); the strokes must not follow it there, so those frames count as lost."""
    import cv2

    frames, height, width = masks.shape
    radius = max(1, round(ON_OBJECT_MARGIN * max(height, width)))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    finite = np.isfinite(positions).all(-1)
    pixels = np.round(np.where(finite[..., None], positions, 0)).astype(int)
    columns = np.clip(pixels[..., 0], 0, width - 1)
    rows = np.clip(pixels[..., 1], 0, height - 1)
    kept = np.empty(positions.shape[:2], bool)
    for frame in range(frames):
        grown = cv2.dilate(masks[frame].astype(np.uint8), disc) > 0
        kept[frame] = grown[rows[frame], columns[frame]]
    return kept & finite


def object_masks(masker: Masker, video: Video, span: FrameRange, progress) -> np.ndarray:
    """The masker's (T, H, W) masks of ``span``, checked against the video; notes say how much
    of the frame they cover and which frames' masks look wrong
    (:mod:`dmt_core.pipeline.canvas.mask_checks`)."""
    return checked_masks(masker, video, span, progress)[0]


def checked_masks(
    masker: Masker, video: Video, span: FrameRange, progress
) -> tuple[np.ndarray, list[MaskProblem]]:
    """:func:`object_masks` and the problems its notes said."""
    first, stop = span.bounds(len(video), repr(str(video.path)))
    masks = np.asarray(masker.masks(video, span, progress=progress))
    width, height = video.size
    if masks.shape != (stop - first, height, width):
        raise InputError(
            f"masker {masker.name!r} returned masks of shape {masks.shape}; frames {span} of "
            f"{str(video.path)!r} need ({stop - first}, {height}, {width})"
        )
    masks = masks.astype(bool, copy=False)
    _note_share(masker.name, float(masks.mean()))
    trusted = tuple(masker.trusted_frames(video, span))
    return masks, warn_about(masks, first, video, trusted)


def refuse_blind(problems: list[MaskProblem], first: int, frames: int, accept: bool) -> None:
    """Stop a run whose mask checks flag over :data:`BLIND_SHARE` of its ``frames`` frames
    (video frames ``first`` on), unless ``accept`` (``--accept-masks``): one line saying which
    frames, and what to do; the sketch would draw something else there.

    Raises:
        InputError: so many frames flagged, not accepted.
    """
    flagged = sorted({f for problem in problems for f in problem.frames})
    if accept or len(flagged) <= BLIND_SHARE * frames:
        return
    kinds = ", ".join(sorted({problem.kind for problem in problems if problem.frames}))
    raise InputError(
        f"the masks look wrong in {len(flagged)} of {frames} frames ({kinds}: frames "
        f"{frame_runs(flagged)}), so the sketch would draw something else: {REMEDY}; or pass "
        "--accept-masks to sketch them anyway"
    )


#: Mask shares of the frame beyond which the masks are probably not the object's.
ALMOST_NONE, ALMOST_ALL = 0.01, 0.9


def _note_share(masker: str, share: float) -> None:
    """Say how much of the frame the masks cover, and warn when it is almost none or all."""
    LOG.info("masks (%s) cover %.1f%% of the video frame", masker, 100 * share)
    if masker != "none" and not ALMOST_NONE <= share <= ALMOST_ALL:
        LOG.warning(
            "the masks cover %s of the frame (%.1f%%): give the object's mask (--mask FILE) or "
            "choose another masker (--masker NAME)",
            "almost none" if share < ALMOST_NONE else "almost all",
            100 * share,
        )


def prepare(
    video: Video,
    masker: Masker,
    tracker: Tracker,
    tracks: Tracks | None,
    config: RunConfig,
    progress: ProgressCallback | None = None,
) -> Canvas:
    """Masks, tracks and canvas frames for the configured frame range: the masker and the
    tracker see only the frames of ``config.frames``."""
    indices = select_frames(video, config.frames, config.stride)
    first = config.frames.start
    range_masks, problems = checked_masks(masker, video, config.frames, progress)
    frame_share = float(range_masks.mean())  # as object_masks' note says it
    masks = range_masks[indices - first]
    if tracks is None:
        tracks = tracker.track(video, config.frames, masks=range_masks, progress=progress)
    refuse_blind(problems, first, len(range_masks), config.accept_masks)
    if config.loop:
        indices = loop_frames(tracks, indices, video.size)
        masks = masks[: len(indices)]
    fps = (config.fps or video.fps) / config.stride
    path = canvas_path(masks, video.size, config)
    boxes = path.frame_boxes(len(indices))
    size = config.size
    frames = np.empty((len(indices), size, size, 3), np.uint8)
    for k, index in enumerate(indices):
        frame = np.where(masks[k][..., None], video.frame(int(index)), 255).astype(np.uint8)
        frames[k] = warp(frame, tuple(boxes[k]), size)
    canvas_masks = np.stack(
        [
            warp(mask.astype(np.uint8), tuple(box), size, nearest=True) > 0
            for mask, box in zip(masks, boxes, strict=True)
        ]
    )
    positions, visible = tracks_on_canvas(tracks, indices, boxes, size, video.size)
    visible &= on_object(positions, canvas_masks)
    canvas_tracks = Tracks(
        np.where(visible[..., None], positions, np.nan),
        visible,
        fps,
        (size, size),
        first_frame=int(indices[0]),
        frame_step=config.stride,
        box=path.box() if path.is_fixed else tuple((x, y, s) for x, y, s in boxes.tolist()),
    )
    return Canvas(
        frames,
        canvas_masks,
        canvas_tracks,
        fps,
        path,
        indices,
        frame_share,
        config.loop,
        tuple(problems),
    )
