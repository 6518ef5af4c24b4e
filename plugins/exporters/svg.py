"""SVG exporters: ``svg`` (one SMIL-animated file) and ``svg-frames`` (one static file a frame).

Paths are open cubic Beziers (``M x y C ...``), black, round caps and joins, no fill, in SVG's
pixel convention (pixel (i, j) spans [i, i + 1), so dmt's coordinates get +0.5), with the canvas
as viewBox. The animated file carries, per stroke, an ``<animate attributeName="d">`` and one for
``stroke-width``, discrete, with one keyTime per output frame: frame k shows during
[k / K, (k + 1) / K) of the animation's duration, and it loops.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar
from xml.sax.saxutils import quoteattr

from dmt_core.animation import SketchAnimation
from dmt_core.atomic import atomic_path
from dmt_core.interfaces import BaseExporter
from dmt_core.options import option
from dmt_plugins.exporters.frames import Sampled, sample


@dataclass(frozen=True)
class SvgOptions:
    precision: int = option(2, "decimals kept in coordinates and widths", minimum=0, maximum=6)


def path_data(points, precision: int) -> str:
    """SVG path data for one (P, 2) cubic chain in dmt pixels."""
    q = points + 0.5

    def fmt(v: float) -> str:
        text = f"{v:.{precision}f}"
        return text.rstrip("0").rstrip(".") if "." in text else text

    parts = [f"M{fmt(q[0, 0])} {fmt(q[0, 1])}"]
    for k in range((len(q) - 1) // 3):
        c = q[3 * k + 1 : 3 * k + 4]
        parts.append("C" + " ".join(f"{fmt(x)} {fmt(y)}" for x, y in c))
    return "".join(parts)


def _header(width: int, height: int) -> str:
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'viewBox="0 0 {width} {height}">\n<rect width="100%" height="100%" fill="white"/>\n'
        '<g fill="none" stroke="black" stroke-linecap="round" stroke-linejoin="round">\n'
    )


def static_svg(sampled: Sampled, k: int, size: tuple[int, int], precision: int) -> str:
    lines = [_header(*size)]
    for s in range(sampled.points.shape[1]):
        width = f"{sampled.widths[k, s]:.{precision}f}"
        lines.append(
            f'<path d="{path_data(sampled.points[k, s], precision)}" stroke-width="{width}"/>\n'
        )
    lines.append("</g>\n</svg>\n")
    return "".join(lines)


class AnimatedSvgExporter(BaseExporter):
    """One SVG file that plays the animation in a browser (SMIL)."""

    name: ClassVar[str] = "svg"
    summary: ClassVar[str] = "one SMIL-animated SVG (plays in browsers), cubic paths, round caps"
    suffix: ClassVar[str] = ".svg"
    Options: ClassVar[type] = SvgOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        p = self.options.precision
        sampled = sample(animation, fps)
        count = sampled.frames
        duration = count / fps
        key_times = ";".join(
            f"{k / count:.6f}".rstrip("0").rstrip(".") or "0" for k in range(count)
        )
        lines = [_header(*animation.canvas_size)]
        for s in range(sampled.points.shape[1]):
            shapes = [path_data(sampled.points[k, s], p) for k in range(count)]
            widths = [f"{sampled.widths[k, s]:.{p}f}" for k in range(count)]
            timing = (
                f'dur="{duration:.6f}s" repeatCount="indefinite" calcMode="discrete" '
                f'keyTimes="{key_times}"'
            )
            lines.append(f'<path d="{shapes[0]}" stroke-width="{widths[0]}">\n')
            lines.append(
                f'<animate attributeName="d" {timing} values={quoteattr(";".join(shapes))}/>\n'
            )
            lines.append(
                f'<animate attributeName="stroke-width" {timing} values="{";".join(widths)}"/>\n'
            )
            lines.append("</path>\n")
        lines.append("</g>\n</svg>\n")
        with atomic_path(path) as temp:
            Path(temp).write_text("".join(lines), encoding="utf-8")


class SvgFramesExporter(BaseExporter):
    """A folder of static SVGs, ``frame_00000.svg`` ..., one per output frame."""

    name: ClassVar[str] = "svg-frames"
    summary: ClassVar[str] = "a folder of static SVG files, one per output frame"
    suffix: ClassVar[str] = ""
    Options: ClassVar[type] = SvgOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        sampled = sample(animation, fps)
        with atomic_path(path, directory=True) as folder:
            for k in range(sampled.frames):
                text = static_svg(sampled, k, animation.canvas_size, self.options.precision)
                (Path(folder) / f"frame_{k:05d}.svg").write_text(text, encoding="utf-8")
