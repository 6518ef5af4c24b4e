"""Keyframes fitted to the motion: as few as it needs, within a tolerance at every output frame.

Lottie and SMIL play a segment between two keyframes the same way: every value moves on the
straight line between the two keyframes' values, and how far along it is at a time is one
cubic Bezier *easing* of the segment's time fraction, shared by all the values (Lottie's
``o``/``i``, SMIL's ``keySplines``). This module places keyframes on output frames and fits each
segment's easing so that every point stays within ``tolerance`` of its exact position at every
output frame, and makes each segment as long as that allows (greedy, longest first).

The easing's time handles are fixed (``x1``, ``x2`` = 0.33, 0.67, near the 1/3 and 2/3 that
make progress a cubic of time); the curve's y is then linear in the progress handles ``y1``,
``y2``, so fitting them is a linear least squares at the curve parameters of the segment's
frames (solved once per segment length): the best progress at each frame is the projection of
the exact value on the segment's line, and the squared distance grows as (p - p*)^2 with the
same factor at every frame. SMIL needs ``y1``, ``y2`` in [0, 1] (``bounded``); Lottie allows
overshoot. Each keyframe's *value* is fitted too, alternating with the easing: the end of a
segment is the least-squares end of the line from the segment's start, so a chord across a
curved path lies across the arc instead of touching it at both ends; the exact value is the
fallback. Every segment is checked as the file will hold it, rounded.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from dmt_core.errors import ShapeError
from dmt_core.motion.bezier import cubic_weights
from dmt_core.plugin.options import option

#: The default largest error, in pixels at the exported canvas size: a quarter pixel is below
#: what a viewer sees at 1:1 and far below a stroke's width.
DEFAULT_TOLERANCE = 0.25


def tolerance_option(at_zero: str) -> Any:
    """The ``tolerance`` option of an exporter that fits keyframes; ``at_zero`` says what 0
    writes instead."""
    return option(
        DEFAULT_TOLERANCE,
        "largest distance in px of any control point or width from its exact value at any "
        f"output frame, as the file plays; 0: {at_zero}",
        minimum=0,
    )


#: The time handles every fitted easing uses: near 1/3 and 2/3, where progress is nearly a
#: cubic of time (see above), and short to write.
TIME_HANDLES = (0.33, 0.67)


@dataclass(frozen=True)
class Easing:
    """A cubic Bezier from (0, 0) to (1, 1) through (x1, y1) and (x2, y2): a segment's time
    fraction -> progress between its two keyframes."""

    x1: float
    y1: float
    x2: float
    y2: float

    def parameter(self, fraction: np.ndarray) -> np.ndarray:
        """The curve's parameter where its x is ``fraction`` (x increases for handles' x in
        [0, 1]; bisection to 2^-34)."""
        fraction = np.asarray(fraction, dtype=np.float64)
        low, high = np.zeros_like(fraction), np.ones_like(fraction)
        for _ in range(34):
            middle = (low + high) / 2
            below = _bezier(middle, self.x1, self.x2) < fraction
            low, high = np.where(below, middle, low), np.where(below, high, middle)
        return (low + high) / 2

    def progress(self, fraction: np.ndarray) -> np.ndarray:
        """Progress at time fractions in [0, 1]: the curve's y where its x is the fraction."""
        return _bezier(self.parameter(fraction), self.y1, self.y2)

    def rounded(self, decimals: int) -> Easing:
        """The easing as a file writes it, with ``decimals`` decimals."""
        return Easing(*(round(v, decimals) for v in (self.x1, self.y1, self.x2, self.y2)))


def _bezier(t: np.ndarray, first: float, second: float) -> np.ndarray:
    """One coordinate of the cubic from 0 to 1 with inner control values ``first``, ``second``."""
    return cubic_weights(np.asarray(t, float)) @ np.array([0.0, first, second, 1.0])


#: Constant speed, written compactly (any handles with y = x are linear).
LINEAR = Easing(0.0, 0.0, 1.0, 1.0)


@dataclass(frozen=True)
class Keyframes:
    """A property's keyframes: where they are, what they hold, how each segment eases.

    Attributes:
        frames: (M,) increasing output-frame indices, the first 0 and the last K - 1.
        values: (M, N, C) the keyframes' values as written (rounded); a keyframe's value may
            differ from the exact one at its frame by up to the tolerance, which lets the
            straight segments on either side of it hug a curved path.
        easings: M - 1 easings, ``easings[j]`` from ``frames[j]`` to ``frames[j + 1]``.
    """

    frames: tuple[int, ...]
    values: np.ndarray
    easings: tuple[Easing, ...]


@dataclass(frozen=True)
class Written:
    """How a file writes what the fit places: values and easing handles rounded to decimals."""

    decimals: int
    handle_decimals: int = 3

    def values(self, values: np.ndarray) -> np.ndarray:
        return np.round(values.astype(np.float64), self.decimals)


def every_frame(values: np.ndarray, written: Written) -> Keyframes:
    """One keyframe per output frame holding its exact value, linear between them."""
    count = len(values)
    return Keyframes(tuple(range(count)), written.values(values), (LINEAR,) * max(0, count - 1))


def fit_keyframes(
    values: np.ndarray, tolerance: float, written: Written, bounded: bool = False
) -> Keyframes:
    """The fewest keyframes (greedy) that keep every point of ``values`` within ``tolerance``
    as the file plays it: keyframe values and easings rounded as ``written``, each frame
    compared with its exact value.

    Args:
        values: (K, N, C) N points of C coordinates at each of the K output frames; the error
            of a point is its Euclidean distance (C = 2: pixels; C = 1: a width).
        tolerance: the largest distance allowed at any frame, in the values' unit; 0 (or less
            than the rounding of ``written`` itself): every frame is a keyframe.
        bounded: keep the easings' progress handles in [0, 1] (SMIL's keySplines).
    """
    if values.ndim != 3:
        raise ShapeError("fit_keyframes values", ("K", "N", "C"), values.shape)
    exact = values.astype(np.float64)
    rounded = written.values(exact)
    if len(exact) <= 2 or np.linalg.norm(rounded - exact, axis=-1).max() > tolerance:
        return every_frame(exact, written)
    segments = _Segments(exact, rounded, tolerance, written, bounded)
    frames, kept, easings = [0], [rounded[0]], []
    while frames[-1] < len(exact) - 1:
        end, easing, value = segments.longest_from(frames[-1], kept[-1])
        frames.append(end)
        kept.append(value)
        easings.append(easing)
    return Keyframes(tuple(frames), np.stack(kept), tuple(easings))


#: Alternations of easing and end value in a segment's least squares (more change little).
FREE_END_ROUNDS = 3


@functools.cache
def _time_parameters(length: int) -> np.ndarray:
    """The curve parameters at frames 1 ... ``length`` of a segment, for the fitted easings'
    time handles: the same for every such easing, so solved once per segment length."""
    fraction = np.arange(1, length + 1) / length
    return Easing(TIME_HANDLES[0], 0, TIME_HANDLES[1], 0).parameter(fraction)


def _progress(easing: Easing, length: int) -> np.ndarray:
    """``easing``'s progress at frames 1 ... ``length`` of a segment."""
    if (easing.x1, easing.x2) == TIME_HANDLES:
        return _bezier(_time_parameters(length), easing.y1, easing.y2)
    return easing.progress(np.arange(1, length + 1) / length)


@dataclass(frozen=True)
class _Segments:
    exact: np.ndarray  # (K, N, C)
    rounded: np.ndarray  # the same as written
    tolerance: float
    written: Written
    bounded: bool

    def longest_from(self, start: int, value: np.ndarray) -> tuple[int, Easing, np.ndarray]:
        """The farthest keyframe after ``start`` (holding ``value``) that a fitted segment
        reaches within tolerance: doubling the length until it fails, then halving the gap.
        Returns the frame, the easing and the keyframe's value there."""
        last = len(self.exact) - 1
        good = (start + 1, LINEAR, self.rounded[start + 1])  # always within tolerance
        length, bad = 2, None
        while bad is None:
            end = min(start + length, last)
            fitted = self.fit(start, end, value)
            if fitted is None:
                bad = end
            elif end == last:
                return (end, *fitted)
            else:
                good, length = (end, *fitted), length * 2
        while bad - good[0] > 1:
            middle = (good[0] + bad) // 2
            fitted = self.fit(start, middle, value)
            if fitted is None:
                bad = middle
            else:
                good = (middle, *fitted)
        return good

    def fit(self, start: int, end: int, value: np.ndarray) -> tuple[Easing, np.ndarray] | None:
        """An easing and end value (both as written) that play frames ``start`` + 1 to ``end``
        from ``value`` within tolerance, or None: the end value fitted by least squares first,
        then the exact one at ``end``."""
        length = end - start
        offsets = self.exact[start + 1 : end + 1] - value  # (I, N, C), I = length
        chord = self.exact[end] - value
        for _ in range(FREE_END_ROUNDS):
            progress = _progress(self._easing(length, offsets, chord), length)
            chord = np.tensordot(progress, offsets, axes=1) / float(progress @ progress)
        for target in (self.written.values(value + chord), self.rounded[end]):
            easing = self._written_easing(length, offsets, target - value)
            if easing is not None:
                return easing, target
        return None

    def _easing(self, length: int, offsets: np.ndarray, chord: np.ndarray) -> Easing:
        """The least-squares easing along ``chord`` (unrounded)."""
        length2 = float(np.sum(chord * chord))
        if length2 < 1e-18 or length < 2:
            return LINEAR
        best = np.tensordot(offsets[:-1], chord, axes=([1, 2], [0, 1])) / length2
        y1, y2 = _least_squares_handles(_time_parameters(length)[:-1], best, self.bounded)
        return Easing(TIME_HANDLES[0], y1, TIME_HANDLES[1], y2)

    def _written_easing(self, length: int, offsets: np.ndarray, chord: np.ndarray) -> Easing | None:
        """The easing along ``chord`` with as few decimals as keep every frame within
        tolerance, or None."""
        fitted = self._easing(length, offsets, chord)
        for decimals in range(2, self.written.handle_decimals + 1):
            easing = fitted.rounded(decimals)
            played = _progress(easing, length)[:, None, None] * chord
            if np.linalg.norm(offsets - played, axis=-1).max() <= self.tolerance:
                return easing
        return None


def _least_squares_handles(u: np.ndarray, best: np.ndarray, bounded: bool) -> tuple[float, float]:
    """``y1``, ``y2`` whose progress at curve parameters ``u`` is nearest ``best`` (in [0, 1]
    if bounded): the curve's y is linear in them."""
    basis = np.stack([3 * u * (1 - u) ** 2, 3 * u**2 * (1 - u)], axis=1)
    target = best - u**3
    solution, *_ = np.linalg.lstsq(basis, target, rcond=None)
    if not bounded or np.all((solution >= 0) & (solution <= 1)):
        return float(solution[0]), float(solution[1])
    # A box-constrained minimum lies on an edge: fix one handle at a bound, fit the other.
    candidates = []
    for fixed in (0, 1):
        free = 1 - fixed
        column = basis[:, free]
        norm = float(column @ column)
        for bound in (0.0, 1.0):
            rest = target - basis[:, fixed] * bound
            value = float(np.clip(column @ rest / norm, 0, 1)) if norm > 0 else 0.0
            pair = [0.0, 0.0]
            pair[fixed], pair[free] = bound, value
            candidates.append((float(np.sum((basis @ pair - target) ** 2)), pair))
    _, (y1, y2) = min(candidates, key=lambda item: item[0])
    return y1, y2
