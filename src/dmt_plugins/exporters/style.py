"""How an export draws its strokes: colour, width, opacity, caps and joins, and the page.

Every drawing exporter (SVG, Lottie, GIF, PNG, MP4) takes these options at export time, so a
sketch is restyled without optimising it again: ``colour`` (one ``#RRGGBB``, a palette
``#RRGGBB,#RRGGBB,...`` cycled over the strokes in drawing order, or ``video``: each stroke the
median colour of the video under it), ``width_scale``, ``opacity``, ``cap``, ``join`` and
``background`` (``transparent``, ``#RRGGBB``, or ``auto``: white paper, but none in Lottie,
which plays over its page). Strokes paint in drawing order, each over the ones before it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dmt_core.data.animation import SketchAnimation
from dmt_core.errors import InputError
from dmt_core.plugin.options import option

#: Frames of the video the ``video`` colours are sampled from, at most.
COLOUR_FRAMES = 8
WHITE = (255, 255, 255)


@dataclass(frozen=True)
class StyleOptions:
    colour: str = option(
        "#000000",
        "stroke colour: #RRGGBB, a palette #RRGGBB,#RRGGBB,... cycled over the strokes, or "
        "video (each stroke the colour of the video under it)",
    )
    width_scale: float = option(1.0, "stroke widths times this", above=0)
    opacity: float = option(1.0, "stroke opacity", above=0, maximum=1)
    cap: Literal["round", "butt", "square"] = option("round", "line caps")
    join: Literal["round", "miter", "bevel"] = option("round", "line joins")
    background: str = option(
        "auto", "transparent, #RRGGBB, or auto (white; none in Lottie, which plays over its page)"
    )


@dataclass(frozen=True)
class Style:
    """The options resolved for one animation.

    Attributes:
        colours: (S, 3) uint8 RGB of each stroke.
        background: RGB of the page, or None (transparent).
    """

    colours: np.ndarray
    width_scale: float
    opacity: float
    cap: str
    join: str
    background: tuple[int, int, int] | None

    @property
    def one_colour(self) -> tuple[int, int, int] | None:
        """The strokes' colour where they all share one, else None."""
        red, green, blue = (int(c) for c in self.colours[0])
        return (red, green, blue) if np.all(self.colours == self.colours[0]) else None

    @property
    def is_plain(self) -> bool:
        """Black, opaque, round ink on white: what exports drew before styles."""
        return (
            self.one_colour == (0, 0, 0)
            and self.opacity == 1
            and (self.cap, self.join) == ("round", "round")
            and self.background == WHITE
        )


def plain_style(strokes: int) -> Style:
    """The default look: black, opaque, round strokes on white."""
    return Style(np.zeros((strokes, 3), np.uint8), 1.0, 1.0, "round", "round", WHITE)


def parse_colour(text: str) -> tuple[int, int, int]:
    """``#RRGGBB`` -> (R, G, B) in 0..255."""
    digits = text.strip().removeprefix("#")
    if len(digits) != 6 or any(c not in "0123456789abcdefABCDEF" for c in digits):
        raise InputError(f"colour {text!r} is not #RRGGBB (for example '#0050ff')")
    red, green, blue = (int(digits[i : i + 2], 16) for i in (0, 2, 4))
    return red, green, blue


def hex_colour(rgb) -> str:
    """(R, G, B) -> ``#rrggbb``."""
    return "#" + "".join(f"{int(c):02x}" for c in rgb)


def check_style(options: StyleOptions) -> None:
    """Refuse colours and backgrounds that are not written as the options say, in one line."""
    if options.colour.strip() != "video":
        for part in options.colour.split(","):
            parse_colour(part)
    page_colour(options.background, lottie=False)


def page_colour(text: str, lottie: bool) -> tuple[int, int, int] | None:
    """The page under the strokes: None for ``transparent`` (and ``auto`` in Lottie)."""
    if text == "transparent" or (text == "auto" and lottie):
        return None
    return WHITE if text == "auto" else parse_colour(text)


def style_of(animation: SketchAnimation, options: StyleOptions, lottie: bool = False) -> Style:
    """``options`` resolved for ``animation`` (its strokes' colours, its page)."""
    strokes = animation.num_strokes
    if options.colour.strip() == "video":
        colours = video_colours(animation)
    else:
        palette = [parse_colour(part) for part in options.colour.split(",")]
        colours = np.array([palette[s % len(palette)] for s in range(strokes)], np.uint8)
    return Style(
        colours,
        options.width_scale,
        options.opacity,
        options.cap,
        options.join,
        page_colour(options.background, lottie),
    )


def video_colours(animation: SketchAnimation) -> np.ndarray:
    """(S, 3) uint8: each stroke's median colour in its video, over the points along it at up
    to :data:`COLOUR_FRAMES` of its source frames."""
    from pathlib import Path

    from dmt_core.data.placement import canvas_record, in_video_frame
    from dmt_core.data.video import Video
    from dmt_plugins.exporters.centre_lines import polyline

    source = str(dict(animation.metadata).get("source") or "")
    if not source or not Path(source).exists():
        raise InputError(
            f"colour video samples the source video, and {source!r} is not there; run the "
            "export where the video is, or give the strokes a #RRGGBB colour"
        )
    placed = in_video_frame(animation)
    indices = np.asarray(canvas_record(placed)["video_indices"], int)
    video = Video.open(source)
    rows = np.unique(np.linspace(0, len(indices) - 1, min(COLOUR_FRAMES, len(indices))).round())
    times = placed.frame_times()[rows.astype(int)]
    samples: list[list[np.ndarray]] = [[] for _ in range(animation.num_strokes)]
    for row, frame_points in zip(rows.astype(int), placed.control_points(times), strict=True):
        frame = video.frame(int(indices[row]))
        height, width = frame.shape[:2]
        for s, stroke in enumerate(frame_points):
            xy = np.rint(polyline(stroke)).astype(int)
            inside = (xy[:, 0] >= 0) & (xy[:, 0] < width) & (xy[:, 1] >= 0) & (xy[:, 1] < height)
            samples[s].append(frame[xy[inside, 1], xy[inside, 0]])
    colours = [
        np.median(np.concatenate(found), axis=0) if sum(map(len, found)) else (0, 0, 0)
        for found in samples
    ]
    return np.asarray(colours).round().astype(np.uint8)
