"""Masks that say when they fail: every frame's mask checked against the clip's own masks.

A mask that shrinks onto a part of the object (a propagation that lost the body and kept the
head), grows over the background, vanishes or jumps in size from one frame to the next makes
strokes crowd, fade or wander in those frames, while the first frame looks fine. The checks
compare each frame's area with the clip's median and with the frame before; their notes name the
frames and what to do.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from dmt_core.checks import check_shape

LOG = logging.getLogger("dmt.masks")

#: A frame's mask under this share of the clip's median area has shrunk onto a part.
SHRUNK = 0.5
#: A frame's mask over this multiple of the clip's median area has grown over the background.
GROWN = 2.0
#: Between two frames whose masks are both of a normal size, an area ratio beyond this (either
#: way) is a sudden jump: a real object changes its size on screen gradually.
JUMP = 2.0

#: What a user does about masks that fail.
REMEDY = (
    "add a keyframe there (--masks DIR, masks named by frame number) or look at them with "
    "dmt mask --preview FILE.mp4"
)


@dataclass(frozen=True)
class MaskProblem:
    """Frames whose masks fail one check.

    Attributes:
        kind: ``"empty"``, ``"shrink"``, ``"grow"`` or ``"jump"`` (the frame after a jump).
        frames: their video frame numbers.
    """

    kind: str
    frames: tuple[int, ...]

    def message(self) -> str:
        """One line: what the masks do, in which frames, and what to do."""
        where = ("frame " if len(self.frames) == 1 else "frames ") + frame_runs(self.frames)
        said = {
            "empty": f"masks are empty in {where}",
            "shrink": f"masks shrink to under {SHRUNK:g}x their median area in {where}",
            "grow": f"masks grow to over {GROWN:g}x their median area in {where}",
            "jump": f"masks jump in size (over {JUMP:g}x from the frame before) at {where}",
        }[self.kind]
        return f"{said}: {REMEDY}"


def mask_problems(masks: np.ndarray, first_frame: int = 0) -> list[MaskProblem]:
    """The problems of a clip's (T, H, W) bool masks, frame ``first_frame`` first; none for a
    clip whose masks are all empty (nothing to compare with) or of one frame."""
    check_shape(masks, ("T", "H", "W"), "masks")
    areas = masks.reshape(len(masks), -1).sum(axis=1).astype(float)
    if len(areas) < 2 or not areas.any():
        return []
    median = float(np.median(areas[areas > 0]))
    empty = areas == 0
    shrunk = ~empty & (areas < SHRUNK * median)
    grown = areas > GROWN * median
    normal = ~(empty | shrunk | grown)
    ratio = np.maximum(areas[1:], 1) / np.maximum(areas[:-1], 1)
    jumped = np.zeros(len(areas), bool)
    jumped[1:] = normal[1:] & normal[:-1] & ((ratio > JUMP) | (ratio < 1 / JUMP))
    problems = []
    for kind, flags in (("empty", empty), ("shrink", shrunk), ("grow", grown), ("jump", jumped)):
        if flags.any():
            problems.append(
                MaskProblem(kind, tuple(int(first_frame + t) for t in np.flatnonzero(flags)))
            )
    return problems


def warn_about(masks: np.ndarray, first_frame: int = 0) -> list[MaskProblem]:
    """Say each problem of ``masks`` as a warning note (see :mod:`dmt_core.notes`)."""
    problems = mask_problems(masks, first_frame)
    for problem in problems:
        LOG.warning("%s", problem.message())
    return problems


def frame_runs(frames: tuple[int, ...] | list[int]) -> str:
    """Frame numbers as runs: ``(3, 4, 5, 9)`` -> ``"3-5, 9"``."""
    runs: list[list[int]] = []
    for frame in sorted(frames):
        if runs and frame == runs[-1][1] + 1:
            runs[-1][1] = frame
        else:
            runs.append([frame, frame])
    return ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs)
