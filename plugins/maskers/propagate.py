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

Each frame takes the chain from its nearest keyframe: forwards from the keyframe before it,
backwards from the one after it, re-anchored on every keyframe (keyframes keep their own mask).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from dmt_core.errors import InputError
from dmt_core.frames import WHOLE, FrameRange
from dmt_core.interfaces import BaseMasker
from dmt_core.options import option
from dmt_core.progress import ProgressCallback, ProgressStage
from dmt_core.video import Video
from dmt_plugins.maskers.common import large_parts
from dmt_plugins.maskers.keyframes import keyframe_files, read_mask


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
    threshold: int = option(127, "grey level above which a keyframe pixel is on the object",
                            minimum=0, maximum=254)  # fmt: skip


class PropagatingMasker(BaseMasker):
    """Propagates keyframe masks to every frame (see the module)."""

    name: ClassVar[str] = "propagate"
    summary: ClassVar[str] = "masks of every frame from one or a few keyframe masks"
    Options: ClassVar[type] = PropagateOptions

    def validate(self) -> None:
        o = self.options
        if (o.first is None) == (o.folder is None):
            raise InputError(
                "masker 'propagate' needs either a first-frame mask (--mask FILE) or a folder "
                "of keyframe masks (--masks DIR), not both"
            )
        if o.first is not None and not Path(o.first).is_file():
            raise InputError(f"mask {str(o.first)!r} does not exist")
        if o.folder is not None:
            keyframe_files(Path(o.folder))

    def keyframes(self, video: Video, first: int, stop: int) -> dict[int, np.ndarray]:
        """Video frame -> (H, W) bool mask of the keyframes inside [first, stop), checked."""
        self.validate()
        o = self.options
        files = {first: Path(o.first)} if o.first is not None else keyframe_files(Path(o.folder))
        inside = {t: f for t, f in files.items() if first <= t < stop}
        if not inside:
            raise InputError(
                f"no keyframe mask lies in frames {first}:{stop} (masks given for frames "
                f"{', '.join(str(t) for t in sorted(files)[:5])}); give a mask of a frame in the "
                "range"
            )
        # In a folder an empty keyframe says the object is not in that frame.
        empty_allowed = o.folder is not None
        keys = {
            t: read_mask(f, video.size, o.threshold, allow_empty=empty_allowed)
            for t, f in sorted(inside.items())
        }
        if not any(mask.any() for mask in keys.values()):
            raise InputError(
                f"every keyframe mask in {str(o.folder)!r} for frames {first}:{stop} is empty: at "
                "least one must mark the object"
            )
        return keys

    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        first, stop = frames.bounds(len(video), repr(str(video.path)))
        keys = self.keyframes(video, first, stop)
        width, height = video.size
        result = np.zeros((stop - first, height, width), bool)
        with ProgressStage(progress, "masking", total=stop - first) as stage:
            for start, end, step in chains(sorted(keys), first, stop):
                mask, previous = keys[start], video.frame(start)
                result[start - first] = mask
                if step == -1:  # each keyframe starts one chain each way: count it once
                    stage.advance()
                for index in range(start + step, end, step):
                    current = video.frame(index)
                    mask = self.step(mask, previous, current)
                    result[index - first], previous = mask, current
                    stage.advance()
        return result

    def step(self, mask: np.ndarray, previous: np.ndarray, current: np.ndarray) -> np.ndarray:
        """The mask of ``current`` from the mask of ``previous`` (both (H, W, 3) uint8 RGB)."""
        prior = moved_mask(mask, previous, current)
        if prior.sum() < 16:
            return prior
        band = max(2, round(self.options.band * np.sqrt(prior.sum())))
        return large_parts(grabcut(current, prior, band, self.options.iterations))


def chains(keys: list[int], first: int, stop: int) -> list[tuple[int, int, int]]:
    """(keyframe, end (exclusive), step) of each propagation: every frame is reached from its
    nearest keyframe, forwards (step 1) or backwards (step -1)."""
    runs = [(keys[0], first - 1, -1)]
    for here, after in itertools.pairwise(keys):
        middle = (here + after) // 2
        runs += [(here, middle + 1, 1), (after, middle, -1)]
    runs.append((keys[-1], stop, 1))
    return runs


def moved_mask(mask: np.ndarray, previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """``mask`` moved by the similarity transform of its corners from ``previous`` to
    ``current`` (unmoved where too few corners are found or tracked)."""
    import cv2

    grey0 = cv2.cvtColor(previous, cv2.COLOR_RGB2GRAY)
    grey1 = cv2.cvtColor(current, cv2.COLOR_RGB2GRAY)
    corners = object_points(grey0, mask)
    if len(corners) < 8:
        return mask
    moved, found, _ = cv2.calcOpticalFlowPyrLK(grey0, grey1, corners, None, winSize=(21, 21),
                                               maxLevel=4)  # fmt: skip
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


def object_points(grey: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(N, 1, 2) float32 points to follow the object by: its corners (Shi-Tomasi), topped up
    with a grid over the mask where a small object has fewer than 8 corners."""
    import cv2

    corners = cv2.goodFeaturesToTrack(grey, 400, 0.01, 5, mask=mask.astype(np.uint8) * 255)
    points = np.zeros((0, 1, 2), np.float32) if corners is None else corners
    if len(points) >= 8:
        return points
    ys, xs = np.nonzero(mask)
    step = max(1, int(np.sqrt(len(xs) / 64)))  # about 64 grid points
    grid = np.column_stack([xs, ys])[(xs % step == 0) & (ys % step == 0)]
    return np.concatenate([points, grid.reshape(-1, 1, 2).astype(np.float32)])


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
