"""The ``select`` masker: the object picked by a box and a few clicks on one frame, no mask drawn.

``--box X0,Y0,X1,Y1[@FRAME]`` (pixels, the first frame used unless ``@FRAME`` names another)
and ``--point +X,Y`` / ``--point -X,Y`` (on the object / off it, on the box's frame) say which
object. That frame's mask is segmented offline by GrabCut: outside the box (grown to take in the
positive clicks) is background, inside it probably object, the part of the frame each click is
on certain (its disc and its geodesic region, :mod:`dmt_plugins.maskers.click_regions`); then
the mask's large parts and every part a positive click touches are kept, the clicks' regions
put on their side last (clicks bind). The clicks are answered one by one, in the order given,
as a user makes them: the box's mask first, then with each click the frame segmented again
from the box and the clicks so far, of which only the changes that touch the new click are
taken (:func:`segment_click_by_click`). The mask is then propagated to every frame as the
``propagate`` masker does from a keyframe. With a promptable segmenter's files (``encoder`` and
``decoder``, the ``sam`` masker's contract) the box and clicks are its prompt on that frame
instead, and the object is followed by it as ``sam`` does.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import re
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.video import Video
from dmt_core.errors import InputError
from dmt_core.plugin.interfaces import BaseMasker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback
from dmt_plugins.maskers.click_regions import click_regions
from dmt_plugins.maskers.common import large_parts
from dmt_plugins.maskers.prompting import Follower
from dmt_plugins.maskers.propagate import PropagatingMasker
from dmt_plugins.maskers.sam import segmenter_of
from dmt_plugins.maskers.segmenter import OFF, ON, OnnxSegmenter, Prompt

#: A click's disc of certain object (or background): this share of the box's shorter side.
#: Chosen leave-one-out over the fifteen DAVIS dev clips from 0.03, 0.06, 0.1 and 0.15 (12 of
#: 15 folds pick 0.06; docs/pipeline.md).
CLICK_RADIUS = 0.06
#: How far a click speaks for the part it is on: its geodesic ball's reach
#: (:mod:`dmt_plugins.maskers.click_regions`), this share of the box's shorter side. Chosen
#: leave-one-out over the fifteen DAVIS dev clips from 0 (the disc alone), 0.15 and 0.3 with
#: edge costs 0.5, 1 and 2 (all 15 folds pick 0.3 and 1; docs/pipeline.md).
CLICK_REACH = 0.3
#: With clicks, the mask keeps at least this share of what the box alone finds outside the
#: regions clicked off, else GrabCut's relearnt colours lost the object and the box's mask
#: (with the clicks' regions) is kept. Low: a click off a reflection rightly takes out more
#: than its own region (blackswan: half the box's mask); a lost object keeps next to nothing.
KEPT_SHARE = 0.1
#: Clicks on and off the object closer than this (px) say opposite things of one spot.
CONTRADICTION_PX = 3
#: GrabCut iterations on the selected frame.
SEGMENT_ITERATIONS = 5

_BOX = re.compile(r"^\s*([-\d.]+),([-\d.]+),([-\d.]+),([-\d.]+)\s*(?:@\s*(\d+))?\s*$")
_POINT = re.compile(r"^\s*([+-])\s*([\d.]+)\s*,\s*([\d.]+)\s*$")


@dataclass(frozen=True)
class SelectOptions:
    box: str = option("", "the object's box X0,Y0,X1,Y1 in pixels, @FRAME for another frame")
    points: str = option("", "clicks on the box's frame: +X,Y on the object, -X,Y off it")
    encoder: Path | None = option(None, "a promptable segmenter's encoder (see masker 'sam')")
    decoder: Path | None = option(None, "its decoder; with both, it segments and follows")


@dataclass(frozen=True)
class Selection:
    """A parsed selection: the box (x0, y0, x1, y1), its frame (None: the first used), and the
    clicks (x, y) on and off the object."""

    box: tuple[float, float, float, float]
    frame: int | None
    on: tuple[tuple[float, float], ...]
    off: tuple[tuple[float, float], ...]


def parse_selection(box: str, points: str) -> Selection:
    """``box`` and ``points`` as the options give them.

    Raises:
        InputError: no box, a box or click not in that form, or an empty box.
    """
    if not box.strip():
        raise InputError("masker 'select' needs the object's box: --box X0,Y0,X1,Y1[@FRAME]")
    found = _BOX.match(box)
    if found is None:
        raise InputError(f"box {box!r} is not X0,Y0,X1,Y1[@FRAME] (e.g. 120,40,380,300@12)")
    x0, y0, x1, y1 = (float(v) for v in found.groups()[:4])
    if x1 <= x0 or y1 <= y0:
        raise InputError(f"box {box!r} is empty: X1 must exceed X0 and Y1 exceed Y0")
    frame = int(found.group(5)) if found.group(5) is not None else None
    on: list[tuple[float, float]] = []
    off: list[tuple[float, float]] = []
    for text in points.replace(";", " ").split():
        click = _POINT.match(text)
        if click is None:
            raise InputError(f"click {text!r} is not +X,Y (on the object) or -X,Y (off it)")
        sign, x, y = click.groups()
        (on if sign == "+" else off).append((float(x), float(y)))
    return Selection((x0, y0, x1, y1), frame, tuple(on), tuple(off))


class SelectingMasker(BaseMasker):
    """Masks of every frame from a box and clicks on one frame (see the module)."""

    name: ClassVar[str] = "select"
    summary: ClassVar[str] = "the object picked by a box and clicks on one frame, propagated"
    Options: ClassVar[type] = SelectOptions

    def validate(self) -> None:
        parse_selection(self.options.box, self.options.points)
        self.segmenter()

    def segmenter(self) -> OnnxSegmenter | None:
        """The promptable segmenter's files, opened and checked once; None without them."""
        o = self.options
        if o.encoder is None and o.decoder is None:
            return None
        if "_segmenter" not in self.__dict__:
            self.__dict__["_segmenter"] = segmenter_of(o.encoder, o.decoder, 0, self.name)
        return self.__dict__["_segmenter"]

    def trusted_frames(self, video: Video, frames: FrameRange = WHOLE) -> tuple[int, ...]:
        first, _ = frames.bounds(len(video), repr(str(video.path)))
        return (self.selected_frame(first),)

    def selected_frame(self, first: int) -> int:
        """The video frame the box and clicks are on (the range's ``first`` unless @FRAME)."""
        selection = parse_selection(self.options.box, self.options.points)
        return first if selection.frame is None else selection.frame

    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        first, stop = frames.bounds(len(video), repr(str(video.path)))
        selection = parse_selection(self.options.box, self.options.points)
        frame = self.selected_frame(first)
        if not first <= frame < stop:
            raise InputError(
                f"the box is on frame {frame}, which is not in frames {first}:{stop}; give a "
                "frame of the range after @"
            )
        segmenter = self.segmenter()
        if segmenter is None:
            steps = selections_click_by_click(self.options.box, self.options.points)
            key = segment_click_by_click(video.frame(frame), steps)
            return PropagatingMasker().from_keyframes(video, {frame: key}, first, stop, progress)
        key = segmented_by_prompt(segmenter, video.frame(frame), selection, frame)
        return Follower(segmenter).masks(video, {frame: key}, first, stop, progress)


def segmented_by_prompt(
    segmenter: OnnxSegmenter, image: np.ndarray, selection: Selection, frame: int
) -> np.ndarray:
    """(H, W) bool: the object the promptable segmenter finds from ``selection``'s box and
    clicks on ``image`` (frame ``frame``).

    Raises:
        InputError: the box or a click outside the frame, or nothing found in the box.
    """
    height, width = image.shape[:2]
    _, radius = _checked(selection, image)
    clicks = [*selection.on, *selection.off]
    labels = [ON] * len(selection.on) + [OFF] * len(selection.off)
    prompt = Prompt(
        selection.box, np.array(clicks, np.float32).reshape(-1, 2), np.array(labels, np.int64)
    )
    logits, _ = segmenter.decode(segmenter.encode(image), prompt, (width, height))
    if not (logits > 0).any():
        raise InputError(
            f"the segmenter found no object in the box on frame {frame}; draw the box around "
            "the object, or click on it (+X,Y)"
        )
    on, off = click_discs(selection, (height, width), radius)
    return ((logits > 0) | on) & ~off


def click_discs(
    selection: Selection, shape: tuple[int, int], radius: int
) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) bool discs of ``radius`` px around the clicks on the object and off it. Discs of
    opposite clicks never overlap: near a thin part both shrink (to 1 px at least)."""
    import cv2

    discs = []
    for points, others in ((selection.on, selection.off), (selection.off, selection.on)):
        disc = np.zeros(shape, np.uint8)
        for x, y in points:
            nearest = min((np.hypot(x - a, y - b) for a, b in others), default=np.inf)
            reach = int(min(radius, max(1, (nearest - 1) // 2)))
            cv2.circle(disc, (round(x), round(y)), reach, 1, -1)
        discs.append(disc > 0)
    return discs[0], discs[1]


def clicked_regions(
    image: np.ndarray, selection: Selection, radius: int, reach: float
) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) bool: where the clicks on the object and off it say so: each click's disc of
    ``radius`` px and the part of the frame around it up to ``reach`` px of geodesic path
    (:func:`~dmt_plugins.maskers.click_regions.click_regions`); a click's own disc wins over
    the other sign's region."""
    on, off = click_discs(selection, image.shape[:2], radius)
    if reach <= radius:
        return on, off
    like_on, like_off = click_regions(image, list(selection.on), list(selection.off), reach)
    on = (on | like_on) & ~off
    return on, (off | like_off) & ~on


def click_radius(width: float, height: float) -> int:
    """A click's disc radius (px) in a box of ``width`` x ``height`` px."""
    return max(2, round(CLICK_RADIUS * min(width, height)))


def bound_by_clicks(mask: np.ndarray, on: np.ndarray, off: np.ndarray) -> np.ndarray:
    """(H, W) bool: ``mask``'s large parts and every part a click on the object touches, with
    the clicks' discs (``on``, ``off``) on their side: the last step, so nothing undoes them."""
    return (large_parts(mask, keep=on) | on) & ~off


def selections_click_by_click(box: str, points: str) -> list[Selection]:
    """The selection of the box alone, then with the first 1, 2, ... clicks of ``points`` (as
    the options give them, :func:`parse_selection`), in their order."""
    clicks = points.replace(";", " ").split()
    return [parse_selection(box, " ".join(clicks[:count])) for count in range(len(clicks) + 1)]


def segment_click_by_click(image: np.ndarray, steps: list[Selection]) -> np.ndarray:
    """(H, W) bool: the object in ``image`` (H, W, 3 RGB) that the last of ``steps`` picks
    (:func:`selections_click_by_click`), each click answered in turn: the frame segmented
    again from the box and the clicks so far (:func:`segment`), and of what that changes only
    the parts that touch the new click's disc taken; then every click's region on its side.

    Segmenting again relearns GrabCut's colour models for the whole frame, so a click could
    change the mask far from where it was made; a click that changes only what it touches does
    what the user asked where the user looks (docs/pipeline.md: 3 clicks 0.787 -> 0.808 mean
    J, leave-one-out).

    Raises:
        InputError: as :func:`segment`; or nothing selected after the last click.
    """
    pixels = np.ascontiguousarray(image)
    frame = hashlib.blake2b(pixels.data, digest_size=16).digest() + repr(pixels.shape).encode()
    mask = _ANSWERS.remembered((frame, steps[0]), lambda: _segmented(image, steps[0]))
    for before, after in itertools.pairwise(steps):
        mask = _ANSWERS.remembered(
            (frame, after), functools.partial(answered_click, image, mask, before, after)
        )
    return _not_empty(mask)


class _Answers:
    """The masks of the last few selections answered, by (frame digest, selection): a user
    adding clicks one at a time (the studio) sends the clicks so far each time, and each
    click then costs one segmentation, not one per click so far. Thread-safe; copies out."""

    def __init__(self, size: int) -> None:
        self.size, self.lock = size, threading.Lock()
        self.masks: OrderedDict[Any, np.ndarray] = OrderedDict()

    def remembered(
        self, key: tuple[bytes, Selection], answer: Callable[[], np.ndarray]
    ) -> np.ndarray:
        """The mask remembered for ``key``, else ``answer()`` (computed outside the lock),
        remembered."""
        with self.lock:
            if key in self.masks:
                self.masks.move_to_end(key)
                return self.masks[key].copy()
        mask = answer()
        with self.lock:
            self.masks[key] = mask.copy()
            while len(self.masks) > self.size:
                self.masks.popitem(last=False)
        return mask


_ANSWERS = _Answers(size=16)


def answered_click(
    image: np.ndarray, mask: np.ndarray, before: Selection, after: Selection
) -> np.ndarray:
    """(H, W) bool: ``mask`` (what ``before`` selected) after the one click ``after`` adds
    (see :func:`segment_click_by_click`), possibly empty."""
    import cv2

    changed = (_segmented(image, after) ^ mask).astype(np.uint8)
    _, parts = cv2.connectedComponents(changed, connectivity=8)
    _, radius = _checked(after, image)
    x, y = after.on[-1] if len(after.on) > len(before.on) else after.off[-1]
    near = np.zeros_like(changed)
    cv2.circle(near, (round(x), round(y)), radius, 1, -1)
    touched = np.unique(parts[(near > 0) & (changed > 0)])
    return edited_by_clicks(image, mask ^ np.isin(parts, touched[touched > 0]), after)


def segment(image: np.ndarray, selection: Selection) -> np.ndarray:
    """(H, W) bool: the object in ``image`` (H, W, 3 RGB) that ``selection`` picks, its
    clicks all at once.

    Raises:
        InputError: the box or a click outside the frame, clicks that contradict each other,
            nothing selected.
    """
    return _not_empty(_segmented(image, selection))


def _not_empty(mask: np.ndarray) -> np.ndarray:
    if not mask.any():
        raise InputError(
            "the box and clicks select nothing on their frame: draw the box around the object "
            "and click on it (+X,Y)"
        )
    return mask


def _segmented(image: np.ndarray, selection: Selection) -> np.ndarray:
    """:func:`segment`, empty where nothing is selected."""
    height, width = image.shape[:2]
    (x0, y0, x1, y1), radius = _checked(selection, image)
    for x, y in selection.on:  # a click on the object outside the box grows the box to it
        x0, y0 = min(x0, int(x) - radius), min(y0, int(y) - radius)
        x1, y1 = max(x1, int(x) + radius + 1), max(y1, int(y) + radius + 1)
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(width, x1), min(height, y1)
    on, off = clicked_regions(image, selection, radius, CLICK_REACH * min(x1 - x0, y1 - y0))
    box = (x0, y0, x1, y1)
    mask = bound_by_clicks(_grabcut(image, box, on, off), on, off)
    if on.any() or off.any():
        # GrabCut relearns its colour models from the clicks' regions; where that loses most
        # of what the box alone found (less the regions clicked off), keep that instead.
        kept = (_grabcut(image, box) | on) & ~off
        if (mask & kept).sum() < KEPT_SHARE * kept.sum():
            mask = bound_by_clicks(kept, on, off)
    return mask


def edited_by_clicks(image: np.ndarray, mask: np.ndarray, selection: Selection) -> np.ndarray:
    """(H, W) bool: ``mask`` corrected by ``selection``'s clicks and nothing else: each click's
    region (:func:`clicked_regions`, sized by the box) joins the mask (+) or leaves it (-).
    A correction the user clicks is then seen where it was clicked; segmenting the frame again
    changed the mask everywhere, and on the demo fish a - click on the body grew it.

    Raises:
        InputError: the box or a click outside the frame, clicks that contradict each other.
    """
    (x0, y0, x1, y1), radius = _checked(selection, image)
    on, off = clicked_regions(image, selection, radius, CLICK_REACH * min(x1 - x0, y1 - y0))
    return (mask | on) & ~off


def _grabcut(
    image: np.ndarray,
    box: tuple[int, int, int, int],
    on: np.ndarray | None = None,
    off: np.ndarray | None = None,
) -> np.ndarray:
    """(H, W) bool: GrabCut's object on ``image`` (H, W, 3 RGB): outside ``box`` (x0, y0, x1,
    y1) background, inside probably object, ``on`` / ``off`` ((H, W) bool) certain."""
    import cv2

    x0, y0, x1, y1 = box
    labels = np.full(image.shape[:2], cv2.GC_BGD, np.uint8)
    labels[y0:y1, x0:x1] = cv2.GC_PR_FGD
    if on is not None and off is not None:
        labels[on], labels[off] = cv2.GC_FGD, cv2.GC_BGD
    models = np.zeros((1, 65)), np.zeros((1, 65))
    bgr = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR)
    cv2.setRNGSeed(0)  # GrabCut's k-means starts from OpenCV's global generator
    try:
        cv2.grabCut(bgr, labels, None, *models, SEGMENT_ITERATIONS, cv2.GC_INIT_WITH_MASK)
    except cv2.error:  # one colour everywhere: nothing to model; the box is the best guess
        labels[y0:y1, x0:x1] = cv2.GC_PR_FGD
    return (labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)


def _checked(selection: Selection, image: np.ndarray) -> tuple[tuple[int, int, int, int], int]:
    """``selection``'s box (x0, y0, x1, y1) clipped to ``image``'s frame and its clicks' disc
    radius (:func:`click_radius`), the clicks checked first.

    Raises:
        InputError: the box or a click outside the frame, clicks that contradict each other.
    """
    height, width = image.shape[:2]
    box = _inside_frame(selection, width, height)
    _check_clicks(selection, width, height)
    return box, click_radius(box[2] - box[0], box[3] - box[1])


def _inside_frame(selection: Selection, width: int, height: int) -> tuple[int, int, int, int]:
    x0, y0, x1, y1 = selection.box
    if x1 <= 0 or y1 <= 0 or x0 >= width or y0 >= height:
        raise InputError(
            f"box {x0:g},{y0:g},{x1:g},{y1:g} lies outside the {width}x{height} frame; give it "
            "in the frame's pixels (x right, y down, from the top-left corner)"
        )
    return (
        max(0, int(x0)),
        max(0, int(y0)),
        min(width, int(np.ceil(x1))),
        min(height, int(np.ceil(y1))),
    )


def _check_clicks(selection: Selection, width: int, height: int) -> None:
    for sign, points in (("+", selection.on), ("-", selection.off)):
        for x, y in points:
            if not (0 <= x < width and 0 <= y < height):
                raise InputError(f"click {sign}{x:g},{y:g} lies outside the {width}x{height} frame")
    for xa, ya in selection.on:
        for xb, yb in selection.off:
            if np.hypot(xa - xb, ya - yb) < CONTRADICTION_PX:
                raise InputError(
                    f"clicks +{xa:g},{ya:g} and -{xb:g},{yb:g} contradict each other (under "
                    f"{CONTRADICTION_PX} px apart: one says object, the other not); move or "
                    "drop one"
                )
