"""Keyframe masks as users give them: one image for the first frame, or a folder holding masks
of some frames, each named by its frame number (``00000.png``, ``00042.png``).

Every keyframe is checked before any frame is decoded: the file decodes, it is the frames' size,
it is binary (nearly every pixel dark or bright), and no frame has two files. An empty keyframe in
a folder is a correction too: the object is not in that frame (it left, or is hidden); a single
first-frame mask must mark the object.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from dmt_core.data.video import Video, list_images
from dmt_core.errors import InputError
from dmt_plugins.maskers.common import object_mask, read_mask_values

#: A mask pixel counts as binary when its grey level is within this of 0 or of 255.
BINARY_MARGIN = 32
#: Share of pixels allowed to be neither dark nor bright (antialiased edges of a drawn mask).
GREY_SHARE = 0.02


def frame_number(path: Path) -> int:
    """The frame a keyframe file is for: the last run of digits in its name."""
    digits = re.findall(r"\d+", path.stem)
    if not digits:
        raise InputError(
            f"keyframe mask {str(path)!r} has no frame number in its name; name it like the "
            "frame it belongs to, e.g. 00042.png"
        )
    return int(digits[-1])


def keyframe_files(folder: Path) -> dict[int, Path]:
    """Frame number -> file for the mask images in ``folder``.

    Raises:
        InputError: no images, or two files for one frame.
    """
    if not folder.is_dir():
        raise InputError(f"mask folder {str(folder)!r} does not exist")
    files = list_images(folder)
    if not files:
        raise InputError(f"mask folder {str(folder)!r} holds no images")
    found: dict[int, Path] = {}
    for file in files:
        number = frame_number(file)
        if number in found:
            raise InputError(
                f"mask folder {str(folder)!r} has two masks for frame {number}: "
                f"{found[number].name} and {file.name}; keep one"
            )
        found[number] = file
    return found


def read_mask(
    path: Path, size: tuple[int, int], threshold: int = 127, allow_empty: bool = False
) -> np.ndarray:
    """(H, W) bool mask from an image file, checked against the frames' ``size`` (W, H).

    Raises:
        InputError: unreadable, another size, not binary, or empty (unless ``allow_empty``).
    """
    if not path.is_file():
        raise InputError(f"mask {str(path)!r} does not exist")
    image, labelled = read_mask_values(path, size)
    grey = (image > BINARY_MARGIN) & (image < 255 - BINARY_MARGIN)
    if not labelled and grey.mean() > GREY_SHARE:
        raise InputError(
            f"mask {str(path)!r} is not binary ({100 * grey.mean():.0f}% of its pixels are grey); "
            "save it black (background) and white (object)"
        )
    mask = object_mask(image, labelled, threshold, None)  # every labelled object
    if not mask.any() and not allow_empty:
        raise InputError(f"mask {str(path)!r} is empty: it marks no pixel as the object")
    return mask


def check_keyframe_source(
    first_file: Path | None, folder: Path | None, masker: str, otherwise: str = ""
) -> None:
    """Exactly one of a first-frame mask (``--mask FILE``) and a keyframe folder (``--masks
    DIR``) is given, and it is there; ``otherwise`` adds what else the masker takes.

    Raises:
        InputError: neither or both, a missing file, or a folder without keyframe masks.
    """
    if (first_file is None) == (folder is None):
        raise InputError(
            f"masker {masker!r} needs either a first-frame mask (--mask FILE) or a folder of "
            f"keyframe masks (--masks DIR), not both{otherwise}"
        )
    if first_file is not None and not Path(first_file).is_file():
        raise InputError(f"mask {str(first_file)!r} does not exist")
    if folder is not None:
        keyframe_files(Path(folder))


def keyframe_frames(
    first_file: Path | None, folder: Path | None, first: int, stop: int
) -> tuple[int, ...]:
    """The frames of [first, stop) that :func:`read_keyframes` gives a mask for, sorted."""
    if first_file is not None:
        return (first,)
    assert folder is not None, "check_keyframe_source refuses neither"
    return tuple(sorted(t for t in keyframe_files(Path(folder)) if first <= t < stop))


def read_keyframes(
    video: Video,
    first_file: Path | None,
    folder: Path | None,
    threshold: int,
    first: int,
    stop: int,
) -> dict[int, np.ndarray]:
    """Video frame -> (H, W) bool mask of the keyframes inside [first, stop): ``first_file``
    for the range's first frame (``--mask FILE``), or the masks in ``folder`` (``--masks DIR``),
    where an empty mask says the object is not in that frame.

    Raises:
        InputError: no keyframe in the range, a bad mask file, or every keyframe empty.
    """
    if first_file is not None:
        files = {first: Path(first_file)}
    else:
        assert folder is not None, "check_keyframe_source refuses neither"
        files = keyframe_files(Path(folder))
    inside = {t: f for t, f in files.items() if first <= t < stop}
    if not inside:
        raise InputError(
            f"no keyframe mask lies in frames {first}:{stop} (masks given for frames "
            f"{', '.join(str(t) for t in sorted(files)[:5])}); give a mask of a frame in the "
            "range"
        )
    # In a folder an empty keyframe says the object is not in that frame.
    empty_allowed = folder is not None
    keys = {
        t: read_mask(f, video.size, threshold, allow_empty=empty_allowed)
        for t, f in sorted(inside.items())
    }
    if not any(mask.any() for mask in keys.values()):
        raise InputError(
            f"every keyframe mask in {str(folder)!r} for frames {first}:{stop} is empty: at "
            "least one must mark the object"
        )
    return keys
