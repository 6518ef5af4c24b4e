"""Strokes that draw themselves on: when each stroke of an export starts and ends its reveal.

A draw-on reveal (the ``reveal``, ``stagger`` and ``order`` options of the Lottie, SVG and
raster exporters) draws each stroke from its first control point to its last over ``reveal``
seconds, successive strokes (in ``order``) starting ``stagger`` seconds apart, the first at
frame 0. Frame k shows the part of each stroke up to the fraction
``clip((k - start) / (end - start), 0, 1)`` of its length: the first frame has no ink, the
frame the last stroke ends on has the whole sketch, and every frame after it is the export
without a reveal. A reveal that would not end within the animation is refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dmt_core.errors import InputError
from dmt_core.plugin.options import option

ORDERS = ("drawing", "largest", "left", "top")


@dataclass(frozen=True)
class RevealOptions:
    reveal: float = option(
        0.0, "draw-on: seconds each stroke takes to draw itself on (0: no reveal)", minimum=0
    )
    stagger: float = option(0.0, "draw-on: seconds between successive strokes' starts", minimum=0)
    order: Literal["drawing", "largest", "left", "top"] = option(
        "drawing",
        "draw-on order: drawing order, the longest stroke first, or from the left or top edge",
    )


@dataclass(frozen=True)
class Reveal:
    """Each stroke's reveal in output frames (fractional).

    Attributes:
        starts: (S,) the frame each stroke starts drawing on (fraction 0 there).
        ends: (S,) the frame it is whole (fraction 1 from there).
    """

    starts: np.ndarray
    ends: np.ndarray

    def drawn(self, k: int) -> np.ndarray:
        """(S,) the share of each stroke's length frame ``k`` shows."""
        return np.clip((k - self.starts) / (self.ends - self.starts), 0.0, 1.0)

    @property
    def last_frame(self) -> int:
        """The first frame that shows the whole sketch."""
        return int(np.ceil(self.ends.max() - 1e-9))


def stroke_lengths(points: np.ndarray) -> np.ndarray:
    """(S,) lengths of the (S, P, 2) cubic chains, along 24 pieces per cubic."""
    from dmt_plugins.exporters.centre_lines import polyline

    return np.array([np.linalg.norm(np.diff(polyline(p), axis=0), axis=1).sum() for p in points])


def ranks(first: np.ndarray, order: str) -> np.ndarray:
    """(S,) each stroke's place in the reveal, from its (S, P, 2) control points at frame 0."""
    keys = {
        "drawing": np.arange(len(first)),
        "largest": -stroke_lengths(first),
        "left": first[..., 0].min(axis=1),
        "top": first[..., 1].min(axis=1),
    }[order]
    place = np.empty(len(first), int)
    place[np.argsort(keys, kind="stable")] = np.arange(len(first))
    return place


def reveal_of(points: np.ndarray, fps: float, options: RevealOptions) -> Reveal | None:
    """The reveal of an export of ``points`` (K, S, P, 2) at ``fps``, or None without one.

    Raises:
        InputError: the reveal would end after the animation's last frame.
    """
    if options.reveal == 0 and options.stagger == 0:
        return None
    count, strokes = points.shape[:2]
    check_reveal(strokes, count, fps, options)
    starts = ranks(points[0], options.order) * options.stagger * fps
    return Reveal(starts.astype(np.float64), starts + stroke_frames(fps, options))


def stroke_frames(fps: float, options: RevealOptions) -> float:
    """Frames one stroke takes to draw on: at least one, so that it is never whole on the
    frame it starts."""
    return max(options.reveal * fps, 1.0)


def check_reveal(strokes: int, frames: int, fps: float, options: RevealOptions) -> None:
    """Refuse a reveal of ``strokes`` that would not end within ``frames`` output frames.

    Raises:
        InputError: naming the reveal's length and the animation's.
    """
    if options.reveal == 0 and options.stagger == 0:
        return
    last = (strokes - 1) * options.stagger * fps + stroke_frames(fps, options)
    if np.ceil(last - 1e-9) > frames - 1:
        total = (strokes - 1) * options.stagger + options.reveal
        raise InputError(
            f"the draw-on reveal takes {total:g} s ({strokes} strokes, stagger "
            f"{options.stagger:g} s, reveal {options.reveal:g} s) but the animation lasts "
            f"{frames / fps:g} s; give a shorter reveal or stagger"
        )


def cut(line: np.ndarray, share: float) -> np.ndarray:
    """The first ``share`` of the (M, 2) polyline ``line``'s length, as a polyline."""
    if share >= 1:
        return line
    steps = np.linalg.norm(np.diff(line, axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    target = share * along[-1]
    last = int(np.searchsorted(along, target, side="right"))
    if last >= len(line):
        return line
    step = max(steps[last - 1], 1e-12)
    end = line[last - 1] + (target - along[last - 1]) / step * (line[last] - line[last - 1])
    return np.vstack([line[:last], end])


def dash_offsets(reveal: Reveal, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A reveal as SVG dashes: with ``stroke-dasharray="D 2D"``, D (S,) longer than each stroke
    in every frame, the ``stroke-dashoffset`` (K, S) that shows each frame's drawn share of the
    (K, S, P, 2) strokes: D - share * length while drawing (D: nothing), 0 once whole."""
    lengths = np.stack([stroke_lengths(frame) for frame in points])
    dash = np.ceil(lengths.max(axis=0) * 1.01 + 1)
    shares = np.stack([reveal.drawn(k) for k in range(len(points))])
    return np.where(shares >= 1, 0.0, dash - shares * lengths), dash
