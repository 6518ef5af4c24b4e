"""What the builtin maskers share: reading a mask image, a mask per frame, cleaning regions."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from dmt_core.data.frames import FrameRange
from dmt_core.data.video import Video, image_size
from dmt_core.errors import InputError
from dmt_core.progress import ProgressCallback, ProgressStage

#: Parts of a mask smaller than this share of its largest part are dropped.
MIN_PART = 0.1


def read_mask_image(path: Path, size: tuple[int, int]) -> np.ndarray:
    """(H, W) uint8 grey levels of a mask image, checked against the frames' ``size`` (W, H).

    Raises:
        InputError: the file does not decode, or is not the frames' size.
    """
    import cv2

    # The header's size first: a 76 KB PNG can declare 20000 x 20000 pixels (1 GB decoded).
    # Either orientation passes it, as OpenCV applies an EXIF rotation that the header lacks.
    width, height = size
    found = image_size(path)
    if found not in ((width, height), (height, width)):
        raise InputError(
            f"mask {str(path)!r} is {found[0]}x{found[1]} but the frames are {width}x{height}"
        )
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise InputError(f"cannot decode mask image {str(path)!r}")
    if image.shape != (height, width):
        raise InputError(
            f"mask {str(path)!r} is {image.shape[1]}x{image.shape[0]} but the frames are "
            f"{width}x{height}"
        )
    return image


def read_mask_values(path: Path, size: tuple[int, int]) -> tuple[np.ndarray, bool]:
    """(H, W) uint8 values of a mask image, and whether they label objects: a palette image's
    indices (DAVIS 2017), or a grey image whose levels are all small (1..K, most annotation
    tools' label masks), rather than black and white (checked as :func:`read_mask_image`)."""
    from PIL import Image

    # The header's size first (image_size raises for what Pillow cannot read), so that only a
    # palette image of the frames' size is decoded here, once; the others as grey levels.
    if image_size(path) == tuple(size):
        with Image.open(path) as opened:
            if opened.mode == "P":
                return np.asarray(opened, np.uint8), True
    grey = read_mask_image(path, size)
    return grey, 0 < int(grey.max()) <= MAX_LABEL


#: Mask images whose largest level is at most this are labels (one value per object), not
#: black and white masks.
MAX_LABEL = 63


def object_mask(
    values: np.ndarray, labelled: bool, threshold: int, label: int | None
) -> np.ndarray:
    """(H, W) bool: the pixels of object ``label`` (of a labelled image), or of every object
    (``label`` None: any label, or above ``threshold`` in a black and white mask)."""
    if label is not None:
        return values == label
    return values > 0 if labelled else values > threshold


def masks_per_frame(
    video: Video,
    frames: FrameRange,
    progress: ProgressCallback | None,
    mask_of: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """(T, H, W) bool: ``mask_of`` each decoded (H, W, 3) frame of the range, with progress."""
    first, stop = frames.bounds(len(video), repr(str(video.path)))
    width, height = video.size
    result = np.zeros((stop - first, height, width), bool)
    with ProgressStage(progress, "masking", total=stop - first) as stage:
        for row, frame in enumerate(video.frames(first, stop)):
            result[row] = mask_of(frame)
            stage.advance()
    return result


def filled_outlines(mask: np.ndarray, largest_only: bool = False) -> np.ndarray:
    """bool: the outer outlines of ``mask`` (uint8) filled, holes and all; only the largest
    outline with ``largest_only``."""
    import cv2

    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if largest_only and contours:
        contours = [max(contours, key=cv2.contourArea)]
    filled = np.zeros_like(mask)
    cv2.drawContours(filled, contours, -1, 1, -1)
    return filled > 0


def large_parts(mask: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
    """``mask`` without parts smaller than ``MIN_PART`` of its largest part, except the parts
    that touch ``keep`` ((H, W) bool: where the user said the object is)."""
    import cv2

    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), 8)
    if count <= 2:
        return mask
    areas = stats[1:, cv2.CC_STAT_AREA]
    kept = 1 + np.flatnonzero(areas >= MIN_PART * areas.max())
    if keep is not None:
        kept = np.union1d(kept, np.unique(labels[keep & mask]))
    return np.isin(labels, kept)
