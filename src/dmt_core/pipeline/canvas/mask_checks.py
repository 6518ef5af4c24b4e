"""Masks that say when they fail: every frame's mask checked against the clip's own masks.

A mask that shrinks onto a part of the object (a propagation that lost the body and kept the
head), grows over the background, vanishes or jumps in size from one frame to the next makes
strokes crowd, fade or wander in those frames, while the first frame looks fine. The checks
compare each frame's area with the area around it (the user's frames near it, else the median
of the second either side) and with the frame before, and each frame's mask with points
followed from the frame whose mask the user gave: a mask that stays put while the object moves
on, or slides onto the background, keeps its size, but the object's points leave it. Their
notes name the frames and what to do.
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass

import numpy as np

from dmt_core.data.video import Video
from dmt_core.shape_checks import check_shape

LOG = logging.getLogger("dmt.masks")

#: A frame's mask under this share of its expected area (:func:`reference_areas`) has shrunk
#: onto a part.
SHRUNK = 0.5
#: A frame's mask over this multiple of its expected area has grown over the background.
GROWN = 2.0
#: Between two frames whose masks are both of a normal size, an area ratio beyond this (either
#: way) is a sudden jump: a real object changes its size on screen gradually.
JUMP = 2.0

#: A frame whose mask holds under this share of the points followed from the user's frame
#: (:func:`followed_points`) has lost the object: well under what true masks hold, so that a
#: flag is rarely a false alarm (``benchmarks/lost_object.py``; docs/pipeline.md, "A mask that
#: lost the object").
SUPPORTED = 0.5
#: A point counts as on the mask within this share of the mask's size (the square root of its
#: area) of it: points on the outline wobble across it.
SUPPORT_RIM = 0.02
#: Frames with fewer followed points than this are not judged.
SUPPORT_TRACKS = 8
#: Corners seeded on the user's frame's mask (Shi-Tomasi, at least 5 px apart).
FOLLOWED_CORNERS = 400
#: Under this many corners (a small or plain object), a grid over the mask is followed as well.
FEW_CORNERS = 64
#: About how many points that grid has.
GRID_POINTS = 64
#: A point is dropped once tracking it a frame on and back again misses it by more than this
#: (px): points that slip (fast motion, blur, a hidden part) are dropped, not followed onto the
#: background, so the points left are the object's.
ROUND_TRIP = 1.0

#: What a user does about masks that fail.
REMEDY = (
    "add a keyframe there (--masks DIR, masks named by frame number) or look at them with "
    "dmt mask --preview FILE.mp4"
)


@dataclass(frozen=True)
class MaskProblem:
    """Frames whose masks fail one check.

    Attributes:
        kind: ``"empty"``, ``"shrink"``, ``"grow"``, ``"jump"`` (the frame after a jump) or
            ``"lost"`` (the mask holds under :data:`SUPPORTED` of the points followed from the
            user's frame: :func:`lost_problems`).
        frames: their video frame numbers.
    """

    kind: str
    frames: tuple[int, ...]

    def message(self, remedy: str = REMEDY) -> str:
        """One line: what the masks do, in which frames, and what to do (``remedy``: the
        command line's by default; the studio says it in the page's words)."""
        where = ("frame " if len(self.frames) == 1 else "frames ") + frame_runs(self.frames)
        said = {
            "empty": f"masks are empty in {where}",
            "shrink": f"masks shrink to under {SHRUNK:g}x the area around them in {where}",
            "grow": f"masks grow to over {GROWN:g}x the area around them in {where}",
            "jump": f"masks jump in size (over {JUMP:g}x from the frame before) at {where}",
            "lost": f"masks lost the object in {where} (they hold under {SUPPORTED:.0%} of "
            "the points followed from the frame its mask was given on)",
        }[self.kind]
        return f"{said}: {remedy}"


#: The frames either side of a frame whose median area it is compared with: an object coming
#: closer or going away changes its size over seconds, a mask that fails does so in a frame or
#: two (24 frames is a second of DAVIS).
LOCAL_FRAMES = 12


def reference_areas(areas: np.ndarray, trusted: tuple[int, ...] = ()) -> np.ndarray:
    """(T,) the area each frame's mask of ``areas`` (T,) is expected to have: the nearest
    trusted frame's (``trusted``: indices into ``areas`` whose masks the user gave or
    confirmed) within :data:`LOCAL_FRAMES`, else the median area of the non-empty masks within
    :data:`LOCAL_FRAMES` of it. Local, not the clip's: the clip's median flags the first frames of
    an object coming closer, and the good frames where most are wrong; anchored on the user's
    frames, not on their neighbours' (which may be the wrong ones)."""
    frames = len(areas)
    reference = np.zeros(frames)
    anchors = np.array(sorted(trusted), int)
    for t in range(frames):
        if len(anchors):
            nearest = anchors[np.argmin(np.abs(anchors - t))]
            if abs(nearest - t) <= LOCAL_FRAMES and areas[nearest] > 0:
                reference[t] = areas[nearest]
                continue
        around = areas[max(0, t - LOCAL_FRAMES) : t + LOCAL_FRAMES + 1]
        around = around[around > 0]
        reference[t] = float(np.median(around)) if len(around) else 0.0
    return reference


def mask_problems(
    masks: np.ndarray, first_frame: int = 0, trusted: tuple[int, ...] = ()
) -> list[MaskProblem]:
    """The problems of a clip's (T, H, W) bool masks, frame ``first_frame`` first; none for a
    clip whose masks are all empty (nothing to compare with) or of one frame. Sizes are compared
    with :func:`reference_areas`; ``trusted`` (video frame numbers: keyframes, the frame a user
    selected on) are never flagged and anchor the frames near them."""
    check_shape(masks, ("T", "H", "W"), "masks")
    areas = masks.reshape(len(masks), -1).sum(axis=1).astype(float)
    if len(areas) < 2 or not areas.any():
        return []
    anchors = tuple(int(f) - first_frame for f in trusted if 0 <= f - first_frame < len(areas))
    reference = reference_areas(areas, anchors)
    empty = areas == 0
    shrunk = ~empty & (areas < SHRUNK * reference)
    grown = (reference > 0) & (areas > GROWN * reference)
    normal = ~(empty | shrunk | grown)
    ratio = np.maximum(areas[1:], 1) / np.maximum(areas[:-1], 1)
    jumped = np.zeros(len(areas), bool)
    jumped[1:] = normal[1:] & normal[:-1] & ((ratio > JUMP) | (ratio < 1 / JUMP))
    problems = []
    for kind, flags in (("empty", empty), ("shrink", shrunk), ("grow", grown), ("jump", jumped)):
        flags = flags.copy()
        flags[list(anchors)] = False
        if flags.any():
            problems.append(
                MaskProblem(kind, tuple(int(first_frame + t) for t in np.flatnonzero(flags)))
            )
    return problems


def track_support(masks: np.ndarray, positions: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """(T,) float: of the object's tracks visible in each frame, the share that lie on its mask
    (within :data:`SUPPORT_RIM` of it); NaN where fewer than :data:`SUPPORT_TRACKS` are visible.
    The object's tracks are those on the masks in some frame: a tracker may seed points all
    over the frame, and those that never touch the masks say nothing about them.

    Args:
        masks: (T, H, W) bool.
        positions: (T, N, 2) the tracks in the masks' pixels (x, y).
        visible: (T, N) bool.
    """
    bound = check_shape(masks, ("T", "H", "W"), "masks")
    check_shape(positions, ("T", "N", 2), "positions", bound)
    check_shape(visible, ("T", "N"), "visible", bound)
    height, width = masks.shape[1:]
    pixels = np.rint(np.nan_to_num(positions, nan=-1.0)).astype(np.int64)
    seen = visible & ((pixels >= 0) & (pixels < (width, height))).all(axis=-1)
    on = np.zeros(seen.shape, bool)
    for t, mask in enumerate(masks):
        near = near_mask(mask)
        on[t, seen[t]] = near[pixels[t, seen[t], 1], pixels[t, seen[t], 0]]
    counted = seen & on.any(axis=0)  # the object's: on the masks somewhere
    count = counted.sum(axis=1)
    held = (on & counted).sum(axis=1) / np.maximum(count, 1)
    return np.where(count >= SUPPORT_TRACKS, held, np.nan)


def near_mask(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: ``mask`` grown by :data:`SUPPORT_RIM` of its size."""
    import cv2

    rim = max(1, round(SUPPORT_RIM * np.sqrt(mask.sum())))
    kernel = np.ones((2 * rim + 1, 2 * rim + 1), np.uint8)
    return cv2.dilate(mask.astype(np.uint8), kernel) > 0


def object_points(grey: np.ndarray, mask: np.ndarray, few: int) -> np.ndarray:
    """(N, 1, 2) float32 points to follow the object of ``mask`` (H, W) on ``grey`` (H, W)
    by: up to :data:`FOLLOWED_CORNERS` of its corners (Shi-Tomasi, 5 px apart), topped up with
    a grid of about :data:`GRID_POINTS` over the mask where there are fewer than ``few`` (a
    small or plain object)."""
    import cv2

    corners = cv2.goodFeaturesToTrack(
        grey, FOLLOWED_CORNERS, 0.01, 5, mask=mask.astype(np.uint8) * 255
    )
    points = np.zeros((0, 1, 2), np.float32) if corners is None else corners
    if len(points) >= few:
        return points
    ys, xs = np.nonzero(mask)
    every = max(1, int(np.sqrt(len(xs) / GRID_POINTS)))
    grid = np.column_stack([xs, ys])[(xs % every == 0) & (ys % every == 0)]
    return np.concatenate([points, grid.reshape(-1, 1, 2).astype(np.float32)])


def followed_points(
    video: Video, mask: np.ndarray, start: int, end: int
) -> tuple[np.ndarray, np.ndarray]:
    """Points of video frame ``start``'s ``mask`` (H, W) (:func:`object_points`, topped up
    under :data:`FEW_CORNERS`) followed frame by frame towards ``end`` (exclusive, either side)
    with pyramidal Lucas-Kanade, each dropped once it fails the :data:`ROUND_TRIP` check or
    leaves the frame; never re-seeded, so that a mask which slides onto the background gets no
    points of its own there.

    Returns:
        positions: (F, N, 2) float32 video pixels (x, y), F = ``abs(end - start)``, row 0
            frame ``start``.
        visible: (F, N) bool: still followed.
    """
    import cv2

    step = 1 if end > start else -1
    frames = abs(end - start)
    grey = cv2.cvtColor(video.frame(start), cv2.COLOR_RGB2GRAY)
    points = object_points(grey, mask, FEW_CORNERS)
    positions = np.full((frames, len(points), 2), np.nan, np.float32)
    visible = np.zeros((frames, len(points)), bool)
    positions[0], visible[0] = points[:, 0], True
    height, width = grey.shape
    for row, index in enumerate(range(start + step, end, step), start=1):
        if not visible[row - 1].any():
            break
        following = cv2.cvtColor(video.frame(index), cv2.COLOR_RGB2GRAY)
        ahead, found, _ = cv2.calcOpticalFlowPyrLK(
            grey, following, points, None, winSize=LK_WINDOW, maxLevel=LK_LEVELS
        )
        back, returned, _ = cv2.calcOpticalFlowPyrLK(
            following, grey, ahead, None, winSize=LK_WINDOW, maxLevel=LK_LEVELS
        )
        miss = np.linalg.norm((back - points)[:, 0], axis=1)
        pixel = np.rint(ahead[:, 0])  # the pixel a point is judged on must be in the frame
        inside = ((pixel >= 0) & (pixel <= (width - 1, height - 1))).all(axis=1)
        kept = found[:, 0].astype(bool) & returned[:, 0].astype(bool) & (miss < ROUND_TRIP)
        visible[row] = visible[row - 1] & kept & inside
        positions[row] = np.where(visible[row][:, None], ahead[:, 0], np.nan)
        points, grey = ahead, following
    return positions, visible


#: Lucas-Kanade's window (px) and pyramid levels for :func:`followed_points` and the
#: ``propagate`` masker's motion step.
LK_WINDOW, LK_LEVELS = (21, 21), 4


def followed_support(
    video: Video, masks: np.ndarray, first_frame: int = 0, trusted: tuple[int, ...] = ()
) -> np.ndarray:
    """(T,) the share of the points followed from the user's frames that lie on each frame's
    mask of ``masks`` (T, H, W), video frame ``first_frame`` first (:func:`track_support`; NaN
    where too few are left). Points are seeded on each trusted frame's mask and followed up to
    the next trusted frame; without trusted frames in range (``files``: a mask for every frame),
    from the first frame; the frames before the first trusted one, back from it."""
    check_shape(masks, ("T", "H", "W"), "masks")
    frames = len(masks)
    anchors = sorted(f - first_frame for f in trusted if 0 <= f - first_frame < frames) or [0]
    spans = [(anchors[0], -1)] if anchors[0] > 0 else []
    spans += list(zip(anchors, [*anchors[1:], frames], strict=True))
    support = np.full(frames, np.nan)
    for start, end in spans:
        if not masks[start].any():
            continue
        positions, visible = followed_points(
            video, masks[start], first_frame + start, first_frame + end
        )
        rows = np.arange(start, end, 1 if end > start else -1)
        support[rows] = track_support(masks[rows], positions, visible)
    return support


def lost_problems(
    video: Video, masks: np.ndarray, first_frame: int = 0, trusted: tuple[int, ...] = ()
) -> list[MaskProblem]:
    """The frames of a clip's (T, H, W) masks, video frame ``first_frame`` first, that hold
    under :data:`SUPPORTED` of the points followed from the user's frames
    (:func:`followed_support`): the object moved on and the mask stayed, or slid onto
    something else. Never the ``trusted`` frames themselves, nor empty masks (``"empty"``)."""
    support = followed_support(video, masks, first_frame, trusted)
    return _lost(support, masks, first_frame, trusted)


def _lost(
    support: np.ndarray, masks: np.ndarray, first_frame: int, trusted: tuple[int, ...]
) -> list[MaskProblem]:
    """The ``lost`` problem of the frames whose followed ``support`` (T,) is under
    :data:`SUPPORTED`, but for empty masks and ``trusted`` frames; none where there are none."""
    frames = np.arange(first_frame, first_frame + len(masks))
    empty = ~masks.reshape(len(masks), -1).any(axis=1)  # said as empty
    lost = frames[(support < SUPPORTED) & ~empty & ~np.isin(frames, trusted)]  # NaN: False
    return [MaskProblem("lost", tuple(int(f) for f in lost))] if len(lost) else []


#: A frame whose mask holds at least this share of the points followed from the user's frame
#: has not shrunk onto a part: the object's points still seen all lie on it, and those of the
#: rest were dropped because it is hidden (behind a tree, turned away), so a smaller mask is
#: right there.
HIDDEN = 0.9


def problems_of(
    masks: np.ndarray,
    first_frame: int = 0,
    video: Video | None = None,
    trusted: tuple[int, ...] = (),
) -> list[MaskProblem]:
    """Every problem of a clip's (T, H, W) masks, video frame ``first_frame`` first: their
    sizes (:func:`mask_problems`) and, given the ``video``, the points followed from the
    ``trusted`` frames (:func:`lost_problems`), which also clear a shrink where the object is
    partly hidden (:data:`HIDDEN`)."""
    problems = mask_problems(masks, first_frame, trusted)
    if video is None:
        return problems
    support = followed_support(video, masks, first_frame, trusted)
    shrunk = {f for p in problems if p.kind == "shrink" for f in p.frames}
    hidden = set(hidden_frames(support, shrunk, first_frame))
    kept = []
    for problem in problems:
        frames = tuple(f for f in problem.frames if problem.kind != "shrink" or f not in hidden)
        if frames:
            kept.append(MaskProblem(problem.kind, frames))
    return kept + _lost(support, masks, first_frame, trusted)


def hidden_frames(support: np.ndarray, shrunk: set[int], first_frame: int) -> list[int]:
    """The video frames (``first_frame`` first) whose smaller masks the followed points
    explain as the object partly hidden: ``support`` (T,) at least :data:`HIDDEN`, and the
    shrunk frames (``shrunk``) right after such a frame where the points are too few to judge
    (the object went on out of sight, and nothing since says otherwise)."""
    hidden, hiding = [], False
    for t, share in enumerate(support):
        frame = first_frame + t
        hiding = share >= HIDDEN or (hiding and np.isnan(share) and frame in shrunk)
        if hiding:
            hidden.append(frame)
    return hidden


def warn_about(
    masks: np.ndarray,
    first_frame: int = 0,
    video: Video | None = None,
    trusted: tuple[int, ...] = (),
) -> list[MaskProblem]:
    """Say each problem of ``masks`` (:func:`problems_of`) as a warning note (see
    :mod:`dmt_core.notes`); ``trusted``: the video frames whose masks the user gave
    (:meth:`~dmt_core.plugin.interfaces.Masker.trusted_frames`). Masks of the whole frame
    (``--masker none``) have nothing to check: they are what they say."""
    if masks.all():
        return []
    problems = problems_of(masks, first_frame, video, trusted)
    for problem in problems:
        LOG.warning("%s", problem.message())
    return problems


#: Flagged frames this many frames apart or closer are one stretch to correct.
CORRECTION_GAP = 2


def frames_to_correct(
    problems: list[MaskProblem],
    first_frame: int,
    frames: int,
    trusted: tuple[int, ...] = (),
    count: int = 2,
) -> tuple[int, ...]:
    """Up to ``count`` video frames of a range (``frames`` from ``first_frame``) whose masks a
    user should correct first, most useful first: the middle frame of each stretch of frames
    the checks flag (``problems``; flagged frames :data:`CORRECTION_GAP` apart or closer are one
    stretch), the longest first, since a correction becomes a keyframe and propagation from it
    mends the stretch on both sides; then, where the checks flag fewer stretches, the middle of
    the longest stretch between the ``trusted`` frames, those already proposed and the range's
    ends (where propagation has come farthest from what the user gave)."""
    stretches: list[list[int]] = []
    for frame in sorted({f for problem in problems for f in problem.frames}):
        if stretches and frame - stretches[-1][1] <= CORRECTION_GAP:
            stretches[-1][1] = frame
        else:
            stretches.append([frame, frame])
    stretches.sort(key=lambda s: (s[0] - s[1], s[0]))
    chosen = [(a + b) // 2 for a, b in stretches[:count]]
    last = first_frame + frames - 1
    while len(chosen) < count:
        known = sorted({first_frame, last, *trusted, *chosen})
        a, b = max(itertools.pairwise(known), key=lambda gap: gap[1] - gap[0], default=(0, 0))
        middle = (a + b) // 2
        if middle in (a, b) or middle in chosen:
            break
        chosen.append(middle)
    return tuple(chosen)


def frame_runs(frames: tuple[int, ...] | list[int]) -> str:
    """Frame numbers as runs: ``(3, 4, 5, 9)`` -> ``"3-5, 9"``."""
    runs: list[list[int]] = []
    for frame in sorted(frames):
        if runs and frame == runs[-1][1] + 1:
            runs[-1][1] = frame
        else:
            runs.append([frame, frame])
    return ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs)
