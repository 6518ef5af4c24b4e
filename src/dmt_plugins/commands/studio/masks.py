"""A clip's masks in the studio: picked with a box and clicks, corrected frame by frame,
propagated, checked; each step through the library's own maskers.

The masks of every frame live in the clip's ``masks/`` folder, one PNG per frame named as
``dmt mask`` names them, so a run reads them with ``--masks`` exactly as from the command line;
the keyframes (the frames the user picked or corrected) in ``keyframes/``, which the masker that
``--masks DIR`` chooses for some frames' masks propagates to the rest.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dmt_core import get_plugin
from dmt_core.data.atomic import atomic_path
from dmt_core.data.video import Video, mask_file_names
from dmt_core.errors import InputError
from dmt_core.pipeline.canvas.mask_checks import frames_to_correct, problems_of
from dmt_core.pipeline.settings.selection import Layer, MaskInput, resolve_plugins
from dmt_core.progress import ProgressCallback
from dmt_plugins.commands.studio.workspace import Clip


def select(
    clip: Clip,
    frame: int,
    box: list[float],
    points: list[list[float]],
    progress: ProgressCallback | None = None,
) -> dict:
    """The object picked on ``frame`` by ``box`` (x0, y0, x1, y1) and ``points`` ([x, y, 1]
    on it, [x, y, 0] off it): that frame becomes the only keyframe, and every frame's mask is
    the ``select`` masker's (segmented there, propagated)."""
    _check_frame(clip, frame)
    if len(box) != 4:
        raise InputError(f"a box is [x0, y0, x1, y1], got {box!r}")
    masker = _select_masker(clip, frame, box, points)
    masker.validate()
    with clip.lock:
        clip.cancel_masking.clear()
        masks = np.asarray(masker.masks(clip.video, progress=progress), bool)
        clip.keyframes = {frame: masks[frame]}
        _save_keyframes(clip)
        _save_masks(clip, masks)
    return summary(masks, clip.video, tuple(sorted(clip.keyframes)))


def correct(
    clip: Clip, frame: int, mask: np.ndarray, progress: ProgressCallback | None = None
) -> dict:
    """``mask`` (H, W) is the object on ``frame`` (a brushed or re-clicked correction): it
    joins the keyframes (an empty one says the object is not there) and the frames out to its
    neighbouring keyframes are propagated from them again (:func:`affected_frames`)."""
    _check_frame(clip, frame)
    width, height = clip.video.size
    if mask.shape != (height, width):
        raise InputError(
            f"a mask of frame {frame} must be {width} x {height}, got "
            f"{mask.shape[1]} x {mask.shape[0]}"
        )
    with clip.lock:
        if not clip.keyframes:
            raise InputError("pick the object first (a box on a frame), then correct frames")
        clip.cancel_masking.clear()
        before = dict(clip.keyframes)
        clip.keyframes[frame] = mask.astype(bool)
        start, stop = affected_frames(before, frame, len(clip.video))
        try:
            masks = load_masks(clip)
            masks[start:stop] = _propagated(clip, _save_keyframes(clip), start, stop, progress)
        except BaseException:  # cancelled or failed: the keyframes as they were
            clip.keyframes = before
            _save_keyframes(clip)
            raise
        _save_masks(clip, masks)
    return summary(masks, clip.video, tuple(sorted(clip.keyframes)))


def affected_frames(keyframes: Iterable[int], frame: int, count: int) -> tuple[int, int]:
    """[start, stop) of the frames a keyframe on ``frame`` changes: out to the keyframes on
    either side of it (which keep their masks), or the clip's ends where there is none. The
    maskers of keyframes (``propagate``, ``sam``) make each frame's mask from its nearest
    keyframes on each side alone, so the frames beyond keep theirs, and a correction between
    two keyframes propagates that stretch only."""
    before = [k for k in keyframes if k < frame]
    after = [k for k in keyframes if k > frame]
    return (max(before) if before else 0, min(after) + 1 if after else count)


def cancel(clip: Clip) -> None:
    """Stop the masks being made for ``clip`` (the request making them answers that they
    were cancelled; the clip's masks and keyframes stay as they were).

    Raises:
        InputError: no masks are being made for it.
    """
    if not clip.lock.locked():
        raise InputError("no masks are being made for this clip; nothing to cancel")
    clip.cancel_masking.set()


def _propagated(
    clip: Clip, keyframes: Path, start: int, stop: int, progress: ProgressCallback | None
) -> np.ndarray:
    """Frames [start, stop)'s masks from the keyframe PNGs in ``keyframes``, by the masker
    ``--masks DIR`` chooses for them (``sam`` where the studio has a segmenter's files)."""
    from dmt_core.data.frames import FrameRange

    given = {}
    if clip.segmenter is not None:  # the keyframes go to the segmenter's own masker
        encoder, decoder = clip.segmenter
        given = {"masker": {"name": "sam", "encoder": str(encoder), "decoder": str(decoder)}}
    layers = [Layer("the studio's masker", given)]
    chosen = resolve_plugins(layers, ("masker",), MaskInput(folder=keyframes))
    masker = chosen.with_frame_count(len(clip.video)).create_one("masker")
    masker.validate()
    return np.asarray(masker.masks(clip.video, FrameRange(start, stop), progress), bool)


def corrected_by_clicks(clip: Clip, frame: int, points: list[list[float]]) -> np.ndarray:
    """Frame ``frame``'s mask corrected by ``points`` ([x, y, 1] on the object, [x, y, 0] off
    it): with the clip's segmenter, segmented again from the mask's box and the clicks; else
    each click's region joins or leaves the current mask, nothing else changing
    (:func:`~dmt_plugins.maskers.select.edited_by_clicks`)."""
    from dmt_plugins.maskers.select import Selection, edited_by_clicks

    current = load_mask(clip, frame)
    ys, xs = np.nonzero(current)
    on = [(x, y) for x, y, inside in points if inside]
    off = [(x, y) for x, y, inside in points if not inside]
    if len(xs) == 0 and not on:
        raise InputError(f"frame {frame} has no mask to correct; click on the object (+) first")
    xs = np.concatenate([xs, [x for x, _ in on]])
    ys = np.concatenate([ys, [y for _, y in on]])
    margin = 0.1 * max(float(np.ptp(xs)), float(np.ptp(ys)), 8)
    width, height = clip.video.size
    box = (
        max(0.0, xs.min() - margin),
        max(0.0, ys.min() - margin),
        min(width - 1.0, xs.max() + margin),
        min(height - 1.0, ys.max() + margin),
    )
    if clip.segmenter is None:
        selection = Selection(box, frame, tuple(on), tuple(off))
        return edited_by_clicks(clip.video.frame(frame), current, selection)
    masks = _select_masker(clip, frame, box, points).masks(clip.video, _one_frame(frame))
    return np.asarray(masks[0], bool)


def _select_masker(clip: Clip, frame: int, box: Sequence[float], points: list[list[float]]) -> Any:
    """The ``select`` masker of ``box`` (x0, y0, x1, y1) on ``frame`` and its ``points``
    ([x, y, 1] on the object, [x, y, 0] off it), as ``--box`` and ``--point`` write them, with
    the clip's segmenter files where the studio has them."""
    clicks = " ".join(f"{'+' if on else '-'}{x:g},{y:g}" for x, y, on in points)
    corners = ",".join(f"{v:g}" for v in box)
    files = dict(zip(("encoder", "decoder"), clip.segmenter or (), strict=False))
    return get_plugin("masker", "select", box=f"{corners}@{frame}", points=clicks, **files)


def _one_frame(frame: int):
    from dmt_core.data.frames import FrameRange

    return FrameRange(frame, frame + 1)


#: What a user does about failing masks in the page (the command line's says --masks DIR).
PAGE_REMEDY = (
    "pick one of those frames in the strip (red) and correct its mask with clicks or the brush: "
    "it becomes a keyframe and the other frames follow it"
)


def summary(
    masks: np.ndarray, video: Video | None = None, keyframes: tuple[int, ...] = ()
) -> dict[str, Any]:
    """Each frame's share of the picture, the frames the checks flag (their sizes; given the
    ``video``, the points followed from the ``keyframes`` too), with why, and the frames to
    correct first."""
    found = problems_of(masks, 0, video, keyframes)
    problems = [{"frames": list(p.frames), "what": p.message(PAGE_REMEDY)} for p in found]
    proposed = frames_to_correct(found, 0, len(masks), keyframes) if found else ()
    coverage = masks.reshape(len(masks), -1).mean(axis=1)
    return {
        "coverage": [round(float(c), 5) for c in coverage],
        "problems": problems,
        "correct_first": list(proposed),
    }


def load_masks(clip: Clip) -> np.ndarray:
    """Every frame's current mask, (T, H, W) bool."""
    return np.stack([load_mask(clip, frame) for frame in range(len(clip.video))])


def load_mask(clip: Clip, frame: int) -> np.ndarray:
    """Frame ``frame``'s current mask (H, W) bool."""
    import cv2

    _check_frame(clip, frame)
    name = mask_file_names(clip.video, frame, frame + 1)[0]
    path = clip.masks_folder / name
    if not path.is_file():
        raise InputError("the clip has no masks yet: pick the object with a box first")
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise InputError(f"frame {frame}'s mask {name} cannot be read: pick the object again")
    return image > 127


def _check_frame(clip: Clip, frame: int) -> None:
    if not 0 <= frame < len(clip.video):
        raise InputError(f"frame {frame} is not in the clip (frames 0-{len(clip.video) - 1})")


def _save_keyframes(clip: Clip) -> Path:
    folder = clip.folder / "keyframes"
    names = mask_file_names(clip.video, 0, len(clip.video))
    _write_pngs(folder, {names[k]: mask for k, mask in clip.keyframes.items()})
    return folder


def _save_masks(clip: Clip, masks: np.ndarray) -> None:
    names = mask_file_names(clip.video, 0, len(clip.video))
    _write_pngs(clip.masks_folder, dict(zip(names, masks, strict=True)))


def _write_pngs(folder: Path, masks: dict[str, np.ndarray]) -> None:
    """Replace ``folder`` with one 0/255 PNG per mask, atomically."""
    import cv2

    with atomic_path(folder, force=True, directory=True) as temp:
        for name, mask in masks.items():
            cv2.imwrite(str(Path(temp) / name), mask.astype(np.uint8) * 255)
