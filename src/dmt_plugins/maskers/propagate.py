"""The ``propagate`` masker: masks of every frame from the masks of one or a few keyframes.

From a frame's mask to the next frame's, in two steps:

1. **Motion.** Corners inside the mask are tracked to the next frame (pyramidal Lucas-Kanade)
   and a similarity transform (rotation, scale, shift) is fitted to them with RANSAC; the mask
   moved by it is the prior. One transform for the whole object is far steadier than a dense
   flow warp, which loses fast legs and smears edges frame after frame (measured on the DAVIS
   dev clips: mean J 0.70 with DIS flow, 0.76 with this; docs/pipeline.md).
2. **Refinement.** GrabCut (OpenCV) on the next frame: pixels well inside the prior are object,
   the prior is probably object, a band around it probably background, everything farther
   background. The band is ``band`` x the object's size (the square root of its area), so the
   refinement may move the outline only a little per frame; then only the mask's large parts
   (at least a tenth of the largest) are kept.

Between the two, **the object's colours**: where the motion fit followed the background
instead (a fast, blurred or plain object before textured surroundings), the prior is moved,
by at most ``reach`` x the object's size, to where the keyframe's colours of the object stand
out best from their surroundings (:mod:`.appearance`), so that a chain which slid off the
object finds it again instead of drifting on with the background.

After both, **the object's own points**: corners of the keyframe's mask followed frame by frame
and never re-seeded (:func:`dmt_core.pipeline.canvas.mask_checks.followed_points`, what the mask
checks judge a lost object by). Where a frame's mask holds under ``anchor`` of those still followed,
the chain has lost the object: the keyframe's mask moved by the similarity of those points
from the keyframe, refined, replaces it, if the object's colours stand out more there
(:class:`KeyPoints`); a chain that stuck to the background behind a fast object is put back on
it (DAVIS horsejump-high: mean J 0.32 -> 0.58; docs/pipeline.md).

Keyframes keep their own mask. Frames before the first keyframe or after the last come from
it alone; a frame between two keyframes is propagated from both (forwards from the one before,
backwards from the one after) and the two masks are blended by their signed distance fields,
weighted by how near each keyframe is (:func:`blend`), so the outline moves smoothly from one
keyframe's to the other's with no seam halfway. Next to an empty keyframe (the object is not in
that frame) the nearer keyframe's propagation is taken.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.video import Video
from dmt_core.pipeline.canvas.mask_checks import (
    LK_LEVELS,
    LK_WINDOW,
    SUPPORT_TRACKS,
    followed_points,
    near_mask,
    object_points,
)
from dmt_core.plugin.interfaces import BaseMasker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback, ProgressStage
from dmt_plugins.maskers.appearance import ColourModel, relocated, standout
from dmt_plugins.maskers.common import large_parts
from dmt_plugins.maskers.keyframes import check_keyframe_source, keyframe_frames, read_keyframes


@dataclass(frozen=True)
class PropagateOptions:
    first: Path | None = option(None, "mask of the first frame used (--mask FILE sets it)")
    folder: Path | None = option(
        None, "folder of keyframe masks named by frame number, e.g. 00000.png (--masks DIR)"
    )
    band: float = option(
        0.06, "refinement band, a share of the object's size", minimum=0.01, maximum=0.5
    )
    iterations: int = option(3, "GrabCut iterations per frame", minimum=1, maximum=10)
    reach: float = option(
        0.5,
        "how far a frame's mask may move to the keyframe's colours of "
        "the object, a share of its size (0: never)",
        minimum=0.0,
        maximum=2.0,
    )
    anchor: float = option(
        0.5,
        "where a frame's mask holds under this share of the points followed from the "
        "keyframe, the keyframe's mask moved to them replaces it (0: never)",
        minimum=0.0,
        maximum=1.0,
    )
    threshold: int = option(
        127, "grey level above which a keyframe pixel is on the object", minimum=0, maximum=254
    )


class PropagatingMasker(BaseMasker):
    """Propagates keyframe masks to every frame (see the module)."""

    name: ClassVar[str] = "propagate"
    summary: ClassVar[str] = "masks of every frame from one or a few keyframe masks"
    Options: ClassVar[type] = PropagateOptions

    def validate(self) -> None:
        check_keyframe_source(self.options.first, self.options.folder, self.name)

    def keyframes(self, video: Video, first: int, stop: int) -> dict[int, np.ndarray]:
        """Video frame -> (H, W) bool mask of the keyframes inside [first, stop), checked."""
        self.validate()
        o = self.options
        return read_keyframes(video, o.first, o.folder, o.threshold, first, stop)

    def trusted_frames(self, video: Video, frames: FrameRange = WHOLE) -> tuple[int, ...]:
        first, stop = frames.bounds(len(video), repr(str(video.path)))
        return keyframe_frames(self.options.first, self.options.folder, first, stop)

    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        first, stop = frames.bounds(len(video), repr(str(video.path)))
        return self.from_keyframes(video, self.keyframes(video, first, stop), first, stop, progress)

    def from_keyframes(
        self,
        video: Video,
        keys: dict[int, np.ndarray],
        first: int,
        stop: int,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        """(stop - first, H, W) masks of frames [first, stop) from ``keys`` (video frame ->
        (H, W) bool mask, each inside the range): see the module."""
        order = sorted(keys)
        width, height = video.size
        result = np.zeros((stop - first, height, width), bool)
        between = sum(b - a - 1 for a, b in itertools.pairwise(order))  # reached from both
        with ProgressStage(progress, "masking", total=stop - first + between) as stage:
            for key in order:
                result[key - first] = keys[key]
                stage.advance()
            runs = [(order[0], first - 1), (order[-1], stop)]  # beyond the outer keyframes
            for start, end in runs:
                for index, mask in self.chain(video, keys[start], start, end, stage):
                    result[index - first] = mask
            for a, b in itertools.pairwise(order):
                ahead = dict(self.chain(video, keys[a], a, b, stage))
                back = dict(self.chain(video, keys[b], b, a, stage))
                for index in range(a + 1, b):
                    weight = (b - index) / (b - a)  # of the keyframe before
                    result[index - first] = blend(ahead[index], back[index], weight)
        return result

    def chain(
        self, video: Video, mask: np.ndarray, start: int, end: int, stage: ProgressStage
    ) -> Iterator[tuple[int, np.ndarray]]:
        """(frame, mask) from ``start``'s mask towards ``end`` (exclusive), frame by frame."""
        step = 1 if end > start else -1
        previous = video.frame(start)
        colours = ColourModel.learn(previous, mask) if mask.any() else None
        points = None
        if self.options.anchor > 0 and mask.any():
            points = KeyPoints(mask, *followed_points(video, mask, start, end))
        for row, index in enumerate(range(start + step, end, step), start=1):
            current = video.frame(index)
            mask = self.step(mask, previous, current, colours)
            if points is not None:
                mask = points.held(mask, row, self.options.anchor, current, self, colours)
            previous = current
            stage.advance()
            yield index, mask

    def step(
        self,
        mask: np.ndarray,
        previous: np.ndarray,
        current: np.ndarray,
        colours: ColourModel | None = None,
    ) -> np.ndarray:
        """The mask of ``current`` from the mask of ``previous`` (both (H, W, 3) uint8 RGB),
        moved towards the object's ``colours`` (its chain's keyframe's) where given."""
        prior = moved_mask(mask, previous, current)
        if prior.sum() < 16:
            return prior
        reach = round(self.options.reach * np.sqrt(prior.sum()))
        if colours is not None and reach > 0:
            prior = relocated(prior, colours.objectness(current), reach)
        return self.refined(prior, current)

    def refined(self, prior: np.ndarray, current: np.ndarray) -> np.ndarray:
        """``prior`` (H, W) bool refined on ``current`` (H, W, 3) by GrabCut, large parts kept."""
        band = max(2, round(self.options.band * np.sqrt(prior.sum())))
        return large_parts(grabcut(current, prior, band, self.options.iterations))


@dataclass(frozen=True)
class KeyPoints:
    """A chain's keyframe mask (H, W) and the points followed from it (positions (F, N, 2),
    visible (F, N); row 0 the keyframe):
    :func:`dmt_core.pipeline.canvas.mask_checks.followed_points`."""

    mask: np.ndarray
    positions: np.ndarray
    visible: np.ndarray

    def held(
        self,
        mask: np.ndarray,
        row: int,
        share: float,
        current: np.ndarray,
        masker: PropagatingMasker,
        colours: ColourModel | None = None,
    ) -> np.ndarray:
        """``mask`` of the chain's ``row``-th frame (``current``, (H, W, 3) uint8 RGB); where it
        holds under ``share`` of the points still followed there, the keyframe's mask moved by
        the similarity of those points from the keyframe to this frame and refined by
        ``masker``, unless the keyframe's ``colours`` stand out less there than on ``mask``
        (mean objectness inside minus around: without that referee the moved mask replaced
        right ones where the points were the background's, DAVIS rollerblade 0.70 -> 0.39)."""
        import cv2

        alive = self.visible[row]
        if alive.sum() < SUPPORT_TRACKS or not mask.any():
            return mask
        now = self.positions[row, alive]
        pixels = np.rint(now).astype(int)
        if near_mask(mask)[pixels[:, 1], pixels[:, 0]].mean() >= share:
            return mask
        matrix, _ = cv2.estimateAffinePartial2D(
            self.positions[0, alive], now, method=cv2.RANSAC, ransacReprojThreshold=3
        )
        if matrix is None:
            return mask
        height, width = mask.shape
        prior = cv2.warpAffine(self.mask.astype(np.float32), matrix, (width, height)) > 0.5
        if prior.sum() < 16:
            return mask
        moved = masker.refined(prior, current)
        if colours is not None:  # the points may be the background's: the colours referee
            objectness = colours.objectness(current)
            if standout(objectness, moved) <= standout(objectness, mask):
                return mask
        return moved


#: Two propagations of a frame disagree on where the object is when less than this share of
#: the smaller lies in the other: :func:`blend` takes the nearer keyframe's instead.
BLEND_OVERLAP = 0.5


def blend(before: np.ndarray, after: np.ndarray, weight: float) -> np.ndarray:
    """The mask between two propagations of one frame, ``weight`` of ``before``'s: their signed
    distance fields (positive inside) blended, so that the outline moves smoothly from one to
    the other across the frames between two keyframes, with no seam where one takes over.

    Where the two disagree on where the object is (under ``BLEND_OVERLAP`` of the smaller one
    lies in the other: one chain lost it, and blending two separate blobs would give neither)
    or one is empty (an empty keyframe: the object left or is hidden), there is no outline to
    move: the nearer keyframe's propagation is taken."""
    smaller = min(before.sum(), after.sum())
    if smaller == 0 or (before & after).sum() < BLEND_OVERLAP * smaller:
        return before if weight >= 0.5 else after
    field = weight * signed_distance(before) + (1 - weight) * signed_distance(after)
    return field > 0


def signed_distance(mask: np.ndarray) -> np.ndarray:
    """(H, W) float32: distance to the outline, positive inside ``mask`` (neither empty nor
    full), negative outside."""
    import cv2

    inside = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    outside = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
    return inside - outside


def moved_mask(mask: np.ndarray, previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """``mask`` moved by the similarity transform of its corners from ``previous`` to
    ``current`` (unmoved where too few corners are found or tracked)."""
    import cv2

    grey0 = cv2.cvtColor(previous, cv2.COLOR_RGB2GRAY)
    grey1 = cv2.cvtColor(current, cv2.COLOR_RGB2GRAY)
    corners = object_points(grey0, mask, few=8)
    if len(corners) < 8:
        return mask
    moved, found, _ = cv2.calcOpticalFlowPyrLK(
        grey0, grey1, corners, None, winSize=LK_WINDOW, maxLevel=LK_LEVELS
    )
    found = found.ravel().astype(bool)
    if found.sum() < 8:
        return mask
    matrix, _ = cv2.estimateAffinePartial2D(
        corners[found], moved[found], method=cv2.RANSAC, ransacReprojThreshold=3
    )
    if matrix is None:
        return mask
    height, width = mask.shape
    warped = cv2.warpAffine(mask.astype(np.float32), matrix, (width, height))
    return warped > 0.5


def grabcut(image: np.ndarray, prior: np.ndarray, band: int, iterations: int) -> np.ndarray:
    """GrabCut of ``image`` around ``prior``: object well inside it, probably object on it,
    probably background within ``band`` px of it, background beyond (computed on that window)."""
    import cv2

    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * band + 1, 2 * band + 1))
    inner = cv2.erode(prior.astype(np.uint8), kernel) > 0
    near = cv2.dilate(prior.astype(np.uint8), kernel) > 0
    labels = np.full(prior.shape, cv2.GC_BGD, np.uint8)
    labels[near], labels[prior], labels[inner] = cv2.GC_PR_BGD, cv2.GC_PR_FGD, cv2.GC_FGD
    ys, xs = np.nonzero(near)
    y0, y1 = max(0, ys.min() - 2 * band), min(prior.shape[0], ys.max() + 2 * band + 1)
    x0, x1 = max(0, xs.min() - 2 * band), min(prior.shape[1], xs.max() + 2 * band + 1)
    window = np.ascontiguousarray(labels[y0:y1, x0:x1])
    models = np.zeros((1, 65)), np.zeros((1, 65))
    try:
        bgr = cv2.cvtColor(np.ascontiguousarray(image[y0:y1, x0:x1]), cv2.COLOR_RGB2BGR)
        cv2.setRNGSeed(0)  # GrabCut's k-means starts from OpenCV's global generator
        cv2.grabCut(bgr, window, None, *models, iterations, cv2.GC_INIT_WITH_MASK)
    except cv2.error:  # a window of one colour gives GrabCut nothing to model
        return prior
    result = np.zeros_like(prior)
    result[y0:y1, x0:x1] = (window == cv2.GC_FGD) | (window == cv2.GC_PR_FGD)
    return result
