"""SVG exporters: ``svg`` (one SMIL-animated file) and ``svg-frames`` (one static file a frame).

One ``<path>`` per stroke, with an id (``stroke-01``, ...) and ``class="stroke"``. Paths are
open cubic Beziers (``M x y C ...``), black, round caps and joins, no fill, in SVG's
pixel convention (pixel (i, j) spans [i, i + 1), so dmt's coordinates get +0.5), with the canvas
as viewBox. The animated file carries, per stroke, an ``<animate attributeName="d">`` and one for
``stroke-width`` that loop over the animation's duration K / fps, output frame k at time k / K of
it. Keyframes only where the motion needs them (:mod:`.keyframes`, ``bounded``: SMIL's
keySplines take handles in [0, 1]), ``calcMode="spline"`` between them, the last one held to the
end (for a looping animation, the last is the first frame again at time 1: the seam is exact);
every coordinate and width within ``tolerance`` pixels of its exact value at every output
frame. With ``tolerance`` 0, ``calcMode="discrete"`` and a keyTime every frame: frame k shows
during [k / K, (k + 1) / K). A draw-on reveal (:mod:`.reveal`) dashes each stroke
(``stroke-dasharray`` D 2D, D longer than the stroke ever is) and animates its
``stroke-dashoffset`` (linear, a keyframe every frame of its reveal; 0 once whole): absolute
lengths rather than ``pathLength``, which some renderers (ThorVG) ignore.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar
from xml.sax.saxutils import quoteattr

import numpy as np

from dmt_core.data.animation import SketchAnimation
from dmt_core.data.atomic import atomic_path
from dmt_core.plugin.options import option
from dmt_plugins.exporters.budget import budget_option, write_within_budget
from dmt_plugins.exporters.frame_based import (
    DrawingExporter,
    DrawingOptions,
    Sampled,
    sample,
    stroke_name,
)
from dmt_plugins.exporters.keyframes import Keyframes, Written, fit_keyframes, tolerance_option
from dmt_plugins.exporters.reveal import dash_offsets, reveal_of
from dmt_plugins.exporters.style import WHITE, Style, hex_colour, style_of


@dataclass(frozen=True)
class SvgOptions(DrawingOptions):
    precision: int = option(2, "decimals kept in coordinates and widths", minimum=0, maximum=6)


@dataclass(frozen=True)
class AnimatedSvgOptions(SvgOptions):
    tolerance: float = tolerance_option("a discrete keyframe every frame")
    max_bytes: int = budget_option()


def number(value: float, precision: int) -> str:
    """``value`` with at most ``precision`` decimals, no trailing zeros."""
    text = f"{value:.{precision}f}"
    text = text.rstrip("0").rstrip(".") if "." in text else text
    return "0" if text == "-0" else text


def fraction(value: float, precision: int) -> str:
    """A value in [0, 1] as :func:`number` writes it, without the leading zero (``.25``): SVG's
    number syntax allows it, and keyTimes and keySplines are one such number per keyframe."""
    text = number(value, precision)
    return text[1:] if text.startswith("0.") else text


def path_data(points, precision: int) -> str:
    """SVG path data for one (P, 2) cubic chain in dmt pixels."""
    return svg_path(points + 0.5, precision)


def svg_path(q, precision: int) -> str:
    """SVG path data for one (P, 2) cubic chain in SVG pixels."""
    parts = [f"M{number(q[0, 0], precision)} {number(q[0, 1], precision)}"]
    for k in range((len(q) - 1) // 3):
        c = q[3 * k + 1 : 3 * k + 4]
        parts.append("C" + " ".join(f"{number(x, precision)} {number(y, precision)}" for x, y in c))
    return "".join(parts)


def _header(width: int, height: int, style: Style, frames: int | None = None) -> str:
    """The document's start: the page (``style.background``; none where transparent) and the
    group whose attributes every stroke shares; an animated document records its output frames
    in ``data-frames`` (its keyTimes list only the keyframes)."""
    counted = f' data-frames="{frames}"' if frames is not None else ""
    page = ""
    if style.background is not None:
        fill = "white" if style.background == WHITE else hex_colour(style.background)
        page = f'<rect width="100%" height="100%" fill="{fill}"/>\n'
    shared = style.one_colour
    ink = (
        ""
        if shared is None
        else f' stroke="{"black" if shared == (0, 0, 0) else hex_colour(shared)}"'
    )
    opacity = "" if style.opacity == 1 else f' stroke-opacity="{number(style.opacity, 4)}"'
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'viewBox="0 0 {width} {height}"{counted}>\n{page}'
        f'<g fill="none"{ink} stroke-linecap="{style.cap}" stroke-linejoin="{style.join}"'
        f"{opacity}>\n"
    )


def _identity(s: int, sampled: Sampled, style: Style) -> str:
    """Stroke ``s``'s ``id`` (``stroke-01``, ...) and ``class`` (``stroke``), so an editor or a
    stylesheet can select each; its own ``stroke`` colour where the strokes' colours differ."""
    name = stroke_name(s, sampled.points.shape[1]).replace(" ", "-")
    own = "" if style.one_colour is not None else f' stroke="{hex_colour(style.colours[s])}"'
    return f'id="{name}" class="stroke"{own}'


def static_svg(
    sampled: Sampled,
    k: int,
    size: tuple[int, int],
    precision: int,
    style: Style,
    dashes: tuple[np.ndarray, np.ndarray] | None = None,
) -> str:
    """Frame ``k`` as a static SVG in ``style``; ``dashes`` (:func:`.reveal.dash_offsets`) draw
    each stroke only as far as a reveal has got."""
    lines = [_header(*size, style)]
    for s in range(sampled.points.shape[1]):
        width = number(sampled.widths[k, s], precision)
        dashed = ""
        if dashes is not None and dashes[0][k, s] > 0:
            dashed = _dash(dashes[1][s], dashes[0][k, s], precision)
        lines.append(
            f"<path {_identity(s, sampled, style)} "
            f'd="{path_data(sampled.points[k, s], precision)}" '
            f'stroke-width="{width}"{dashed}/>\n'
        )
    lines.append("</g>\n</svg>\n")
    return "".join(lines)


def _dash(dash: float, offset: float, precision: int) -> str:
    """The attributes of a stroke drawn on as far as ``offset`` shows (:mod:`.reveal`)."""
    return (
        f' stroke-dasharray="{number(dash, precision)} {number(2 * dash, precision)}" '
        f'stroke-dashoffset="{number(offset, precision)}"'
    )


class AnimatedSvgExporter(DrawingExporter):
    """One SVG file that plays the animation in a browser (SMIL)."""

    name: ClassVar[str] = "svg"
    summary: ClassVar[str] = "one SMIL-animated SVG (plays in browsers), cubic paths, round caps"
    suffix: ClassVar[str] = ".svg"
    Options: ClassVar[type] = AnimatedSvgOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        def render(options: AnimatedSvgOptions) -> bytes:
            return AnimatedSvgExporter(options)._document(animation, fps).encode("utf-8")

        write_within_budget(path, self.options, render)

    def _document(self, animation: SketchAnimation, fps: float) -> str:
        """The SVG document of ``animation`` at ``fps`` under this exporter's options."""
        style = style_of(animation, self.options)
        sampled = sample(animation, fps, style.width_scale)
        reveal = reveal_of(sampled.points, fps, self.options)
        dashes = None if reveal is None else dash_offsets(reveal, sampled.points)
        lines = [_header(*animation.canvas_size, style, sampled.frames)]
        for s in range(sampled.points.shape[1]):
            stroke = self._stroke(sampled, s, style)
            if dashes is not None:
                stroke = self._drawn_on(stroke, sampled, dashes, s)
            lines.extend(stroke)
        lines.append("</g>\n</svg>\n")
        return "".join(lines)

    def _drawn_on(
        self, stroke: list[str], sampled: Sampled, dashes: tuple[np.ndarray, np.ndarray], s: int
    ) -> list[str]:
        """Stroke ``s``'s lines with its reveal: the dash attributes on the ``<path>`` (frame
        0's) and an ``<animate>`` of ``stroke-dashoffset``, linear between keyframes at every
        frame of the reveal, held before and after it."""
        offsets, dash = dashes[0][:, s], dashes[1][s]
        p = self.options.precision
        drawing = np.nonzero(offsets > 0)[0]
        frames = sorted({0, *drawing.tolist(), *(drawing + 1).tolist()} & set(range(len(offsets))))
        count = sampled.frames
        times = [number(k / count, 6) for k in frames] + ["1"]
        values = [number(offsets[k], p) for k in frames] + [number(offsets[frames[-1]], p)]
        animate = (
            f'<animate attributeName="stroke-dashoffset" dur="{number(count / sampled.fps, 6)}s" '
            f'repeatCount="indefinite" calcMode="linear" keyTimes="{";".join(times)}" '
            f'values="{";".join(values)}"/>\n'
        )
        opening = stroke[0].replace(">\n", f"{_dash(dash, offsets[0], p)}>\n", 1)
        return [opening, animate, *stroke[1:]]

    def _stroke(self, sampled: Sampled, s: int, style: Style) -> list[str]:
        p = self.options.precision
        # Discrete timing shows the K frames; spline timing also eases into a loop's seam.
        points, widths = (
            (sampled.points, sampled.widths)
            if self.options.tolerance == 0
            else sampled.through_seam()
        )
        animated = {
            "d": (points[:, s] + 0.5, lambda v: svg_path(v, p)),
            "stroke-width": (widths[:, s, None, None], lambda v: number(v[0, 0], p)),
        }
        every = {key: [text(v) for v in exact] for key, (exact, text) in animated.items()}
        lines = [
            f'<path {_identity(s, sampled, style)} d="{every["d"][0]}" '
            f'stroke-width="{every["stroke-width"][0]}">\n'
        ]
        for attribute, (exact, text) in animated.items():
            # A value that never changes needs no <animate> (tolerance 0 keeps every one).
            if len(set(every[attribute])) > 1 or self.options.tolerance == 0:
                timing, values = self._timing(exact, every[attribute], text, sampled)
                lines.append(
                    f'<animate attributeName="{attribute}" {timing} '
                    f"values={quoteattr(';'.join(values))}/>\n"
                )
        lines.append("</path>\n")
        return lines

    def _timing(self, exact, every: list[str], text, sampled: Sampled) -> tuple[str, list[str]]:
        """An ``<animate>``'s timing attributes and its values: a keyframe every frame
        (discrete) at tolerance 0, else the fitted ones (spline)."""
        count, duration = sampled.frames, f'dur="{number(sampled.frames / sampled.fps, 6)}s"'
        if self.options.tolerance == 0:
            times = ";".join(number(k / count, 6) for k in range(count))
            return (
                f'{duration} repeatCount="indefinite" calcMode="discrete" keyTimes="{times}"',
                every,
            )
        placed = fit_keyframes(
            exact, self.options.tolerance, Written(self.options.precision), bounded=True
        )
        values = [text(v) for v in placed.values]
        if sampled.loop:  # the last keyframe is frame K, time 1: the seam itself
            return _spline_timing(placed, count, duration, held=False), values
        return _spline_timing(placed, count, duration, held=True), [*values, values[-1]]


def _spline_timing(placed: Keyframes, count: int, duration: str, held: bool) -> str:
    """Keyframes at ``placed.frames`` (time k / K), eased by keySplines; with ``held``, the
    last keyframe's value held until the loop restarts (an extra key at time 1, linear between
    equal values)."""
    times = [fraction(k / count, 6) for k in placed.frames]
    splines = [" ".join(fraction(v, 3) for v in (e.x1, e.y1, e.x2, e.y2)) for e in placed.easings]
    if held:
        times, splines = [*times, "1"], [*splines, "0 0 1 1"]
    key_times, key_splines = ";".join(times), ";".join(splines)
    return (
        f'{duration} repeatCount="indefinite" calcMode="spline" keyTimes="{key_times}" '
        f'keySplines="{key_splines}"'
    )


class SvgFramesExporter(DrawingExporter):
    """A folder of static SVGs, ``frame_00000.svg`` ..., one per output frame."""

    name: ClassVar[str] = "svg-frames"
    summary: ClassVar[str] = "a folder of static SVG files, one per output frame"
    suffix: ClassVar[str] = ""
    stem: ClassVar[str] = "sketch-svg-frames"
    Options: ClassVar[type] = SvgOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        style = style_of(animation, self.options)
        sampled = sample(animation, fps, style.width_scale)
        reveal = reveal_of(sampled.points, fps, self.options)
        dashes = None if reveal is None else dash_offsets(reveal, sampled.points)
        with atomic_path(path, directory=True) as folder:
            for k in range(sampled.frames):
                text = static_svg(
                    sampled, k, animation.canvas_size, self.options.precision, style, dashes
                )
                (Path(folder) / f"frame_{k:05d}.svg").write_text(text, encoding="utf-8")
