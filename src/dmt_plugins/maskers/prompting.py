"""Following an object through a clip with a promptable segmenter, prompted by point tracks.

As SAM-PT does with point tracks: a keyframe's mask gives the first prompt (its box and points
spread inside it); from each frame to the next the points are tracked (pyramidal Lucas-Kanade,
kept where the forward-backward error is under a pixel) and the box moves by their median
motion; the segmenter's mask of the next frame, from that prompt, gives the prompt after it.

The segmenter's own quality score (SAM's predicted IoU) notices a lost object: below
``min_score`` the frame is segmented again from the **last good prompt** (the prompt that gave
the latest well-scoring mask, its points tracked along since), the better-scoring mask is
kept, and the next frame is prompted from the last good prompt again rather than from a mask
the model doubted, so one bad frame does not walk the prompts off the object.

Each frame is encoded once and its features dropped before the next: memory does not grow
with the clip.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from dmt_core.data.video import Video
from dmt_core.progress import ProgressCallback, ProgressStage
from dmt_plugins.maskers.segmenter import ON, Prompt, Segmenter

LOG = logging.getLogger("dmt.maskers")
#: A tracked point is kept when tracking it back lands within this many pixels of its start.
ROUND_TRIP_PX = 1.0


@dataclass(frozen=True)
class FollowSettings:
    """How the object is followed.

    Attributes:
        points: points spread inside a mask for its prompt (besides its box).
        min_score: the segmenter's score below which a frame falls back to the last good prompt.
    """

    points: int = 8
    min_score: float = 0.5


@dataclass(frozen=True)
class Followed:
    """One frame's result: its mask (H, W) bool, its score (NaN where nothing was segmented:
    an empty keyframe says the object is not there), and whether the last good prompt gave
    it."""

    index: int
    mask: np.ndarray
    score: float
    fell_back: bool


def prompt_of_mask(mask: np.ndarray, count: int) -> Prompt | None:
    """The mask's box and ``count`` points spread inside it (None for an empty mask)."""
    ys, xs = np.nonzero(mask)
    if not len(xs):
        return None
    box = (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1))
    points = interior_points(mask, count)
    return Prompt(box, points, np.full(len(points), ON, np.int64))


def interior_points(mask: np.ndarray, count: int) -> np.ndarray:
    """(K, 2) float32 (x, y), K <= ``count``: the mask's most interior pixel, then each next the
    farthest from those chosen among the pixels at least half as deep (farthest-point sampling),
    so the points spread over the object and keep off its outline."""
    import cv2

    depth = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    ys, xs = np.nonzero(depth >= 0.5 * depth.max())
    stride = len(xs) // 4096 + 1  # an even subset: the sampling's cost stays bounded
    xs, ys = xs[::stride], ys[::stride]
    candidates = np.stack([xs, ys], axis=1).astype(np.float32)
    chosen = [int(np.argmax(depth[ys, xs]))]
    nearest = np.linalg.norm(candidates - candidates[chosen[0]], axis=1)
    while len(chosen) < min(count, len(candidates)):
        chosen.append(int(np.argmax(nearest)))
        nearest = np.minimum(nearest, np.linalg.norm(candidates - candidates[chosen[-1]], axis=1))
    return candidates[chosen] + 0.5  # pixel centres


def track_points(
    previous: np.ndarray, current: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``points`` (N, 2) from grey frame ``previous`` to ``current``: (N, 2) positions and
    (N,) bool, True where the point was tracked there and back within ``ROUND_TRIP_PX``."""
    import cv2

    if not len(points):
        return points, np.zeros(0, bool)
    start = points.reshape(-1, 1, 2).astype(np.float32)
    ahead, found, _ = cv2.calcOpticalFlowPyrLK(previous, current, start, None)
    back, returned, _ = cv2.calcOpticalFlowPyrLK(current, previous, ahead, None)
    error = np.linalg.norm((back - start).reshape(-1, 2), axis=1)
    kept = found.ravel().astype(bool) & returned.ravel().astype(bool) & (error < ROUND_TRIP_PX)
    return ahead.reshape(-1, 2), kept


def moved_prompt(prompt: Prompt, previous: np.ndarray, current: np.ndarray) -> Prompt:
    """``prompt`` on the next frame: its points tracked (lost ones dropped), its box moved by
    their median motion (kept where none was tracked)."""
    moved, kept = track_points(previous, current, prompt.points)
    box = prompt.box
    if box is not None and kept.any():
        dx, dy = np.median(moved[kept] - prompt.points[kept], axis=0)
        box = (box[0] + dx, box[1] + dy, box[2] + dx, box[3] + dy)
    if box is None and not kept.any():
        return prompt  # nothing tracked and no box: the prompt stays where it was
    return Prompt(box, moved[kept], prompt.labels[kept])


class Follower:
    """Follows the object of keyframe masks through a clip (see the module)."""

    def __init__(self, segmenter: Segmenter, settings: FollowSettings = FollowSettings()) -> None:
        self.segmenter, self.settings = segmenter, settings

    def masks(
        self,
        video: Video,
        keys: dict[int, np.ndarray],
        first: int,
        stop: int,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        """(stop - first, H, W) masks of frames [first, stop) from ``keys`` (video frame ->
        (H, W) bool mask, inside the range): keyframes keep their mask; frames before the
        first keyframe and after the last follow it alone; a frame between two keyframes
        follows the nearer (each frame is segmented once)."""
        order = sorted(keys)
        width, height = video.size
        result = np.zeros((stop - first, height, width), bool)
        doubted: list[int] = []
        spans = [(order[0], first - 1), (order[-1], stop)]
        for a, b in itertools.pairwise(order):
            middle = (a + b) // 2
            spans += [(a, middle + 1), (b, middle)]
        with ProgressStage(progress, "masking", total=stop - first) as stage:
            for key in order:
                result[key - first] = keys[key]
                stage.advance()
            for start, end in spans:
                for found in self.chain(video, keys[start], start, end):
                    result[found.index - first] = found.mask
                    if found.score < self.settings.min_score:
                        doubted.append(found.index)
                    stage.advance()
        if doubted:
            LOG.info(
                "the segmenter scored %d frames under %.2f (first %s); the last good "
                "prompt was used there",
                len(doubted),
                self.settings.min_score,
                sorted(doubted)[:5],
            )
        return result

    def chain(self, video: Video, mask: np.ndarray, start: int, end: int) -> Iterator[Followed]:
        """Frame by frame from ``start``'s ``mask`` towards ``end`` (exclusive)."""
        import cv2

        step = 1 if end > start else -1
        count, floor = self.settings.points, self.settings.min_score
        prompt = anchor = prompt_of_mask(mask, count)
        previous = cv2.cvtColor(video.frame(start), cv2.COLOR_RGB2GRAY)
        for index in range(start + step, end, step):
            frame = video.frame(index)
            current = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
            if anchor is None:  # the keyframe is empty: the object is not there
                yield Followed(index, np.zeros(current.shape, bool), float("nan"), False)
                continue
            follows_anchor = prompt is None or prompt is anchor
            anchor = moved_prompt(anchor, previous, current)
            if follows_anchor or prompt is None:
                prompt = anchor
            else:
                prompt = moved_prompt(prompt, previous, current)
            features = self.segmenter.encode(frame)
            logits, score = self.segmenter.decode(features, prompt, video.size)
            fell_back = False
            if score < floor and prompt is not anchor:
                again, again_score = self.segmenter.decode(features, anchor, video.size)
                if again_score > score:
                    logits, score, fell_back = again, again_score, True
            found = logits > 0
            if score >= floor:  # the prompt that scored well is the last good one now
                anchor = anchor if fell_back else prompt
                prompt = prompt_of_mask(found, count) or anchor
            else:
                prompt = anchor  # the next frame starts from the last good prompt
            previous = current
            yield Followed(index, found, score, fell_back)
