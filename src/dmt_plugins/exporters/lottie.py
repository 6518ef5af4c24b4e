"""The ``lottie`` exporter: Lottie JSON (plays in lottie-web, After Effects' Bodymovin format).

One shape layer per stroke (``stroke 01``, ``stroke 02``, ...), each parented to one null
layer (``sketch``), so an editor can select, rename and recolour a stroke and a player can
address it by keypath (``stroke 03.stroke.ink``); the layers are listed last stroke first, so
that stroke 01 is drawn first and the last on top, as SVG and the rasters paint them. Each
holds one group (``stroke``) of an animated path (``sh``) and an animated stroke (``st``: the
style's colour, opacity, caps and joins, :mod:`.style`; a ``background`` colour is a solid
layer under them all). Keyframes only where the motion needs them
(:mod:`.keyframes`: every control point and width within ``tolerance`` pixels of its exact
value at every output frame, as the file plays), each with its Bezier easing to the next
(``o``/``i`` on every keyframe but the last, which lottie-web needs to draw at all); with
``tolerance`` 0 a linear keyframe every frame, with ``hold`` a held one (``h``) every frame.
With a draw-on reveal (:mod:`.reveal`), each group also holds a trim path (``tm``,
``draw-on``) between the path and the stroke, its end animated from 0 to 100 %.
A looping animation (``SketchAnimation.loops``) has its last keyframe at ``op``, holding the
first frame's shape, so a player looping it from ``op`` back to ``ip`` eases into the seam.
Vertices are the cubic chain's on-curve points with their in/out tangents relative to them, in
Lottie's pixel convention (dmt's coordinates + 0.5); the control points are rounded to
``precision`` decimals and the tangents are differences of rounded points, so what a player
draws at a keyframe is the rounded point itself.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from dmt_core.data.animation import SketchAnimation
from dmt_core.plugin.options import option
from dmt_plugins.exporters.budget import budget_option, write_within_budget
from dmt_plugins.exporters.frame_based import DrawingExporter, DrawingOptions, sample, stroke_name
from dmt_plugins.exporters.keyframes import (
    Easing,
    Keyframes,
    Written,
    every_frame,
    fit_keyframes,
    tolerance_option,
)
from dmt_plugins.exporters.reveal import Reveal, reveal_of
from dmt_plugins.exporters.style import Style, hex_colour, style_of


@dataclass(frozen=True)
class LottieOptions(DrawingOptions):
    precision: int = option(2, "decimals kept in coordinates and widths", minimum=0, maximum=6)
    tolerance: float = tolerance_option("a keyframe every frame")
    hold: bool = option(False, "hold each frame (step): a keyframe every frame, no tolerance")
    max_bytes: int = budget_option()


def bezier_shape(points: np.ndarray, precision: int) -> dict[str, Any]:
    """A Lottie bezier for one (P, 2) cubic chain (Lottie pixels), its points rounded."""
    # Round in float64 (float32 would print as 12.350000381469727), points before tangents.
    rounded = np.round(points.astype(np.float64), precision)
    anchors = rounded[::3]
    ins, outs = np.zeros_like(anchors), np.zeros_like(anchors)
    ins[1:] = rounded[2::3] - anchors[1:]
    outs[:-1] = rounded[1::3] - anchors[:-1]

    def r(a: np.ndarray) -> list[list[float]]:
        return [[_number(v) for v in row] for row in np.round(a, precision)]

    # No "c": open is the schema's default, and it would be 10 bytes in every keyframe.
    return {"v": r(anchors), "i": r(ins), "o": r(outs)}


def _number(value: float) -> float | int:
    """A JSON-compact number: integral values without the '.0'."""
    value = float(value)
    return int(value) if value.is_integer() else value


def keyframe_list(
    values: list[Any], placed: Keyframes, hold: bool, scalar: bool
) -> list[dict[str, Any]]:
    """Lottie keyframes: ``values[j]`` at output frame ``placed.frames[j]``, eased to the next."""
    frames = []
    for j, (t, value) in enumerate(zip(placed.frames, values, strict=True)):
        frame: dict[str, Any] = {"t": t, "s": value}
        if j < len(values) - 1:
            if hold:
                frame["h"] = 1
            else:
                frame["o"], frame["i"] = _handles(placed.easings[j], scalar)
        frames.append(frame)
    return frames


def _handles(easing: Easing, scalar: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """Lottie's out handle (of this keyframe) and in handle (of the next), scalars in lists
    for one-dimensional properties."""
    pack = (lambda v: [_number(v)]) if scalar else _number
    return (
        {"x": pack(easing.x1), "y": pack(easing.y1)},
        {"x": pack(easing.x2), "y": pack(easing.y2)},
    )


def placed_keyframes(values: np.ndarray, options: LottieOptions) -> Keyframes:
    """Where ``values`` (K, N, C) get keyframes under ``options``."""
    if options.hold or options.tolerance == 0:
        return every_frame(values, Written(options.precision))
    return fit_keyframes(values, options.tolerance, Written(options.precision))


CAPS = {"butt": 1, "round": 2, "square": 3}
JOINS = {"miter": 1, "round": 2, "bevel": 3}


def lottie_document(
    animation: SketchAnimation, fps: float, options: LottieOptions
) -> dict[str, Any]:
    style = style_of(animation, options, lottie=True)
    sampled = sample(animation, fps, style.width_scale)
    count = sampled.frames
    width, height = animation.canvas_size
    reveal = reveal_of(sampled.points, fps, options)
    seam_points, seam_widths = sampled.through_seam()  # a loop's last keyframe sits at op
    groups = [
        _stroke_group(seam_points[:, s] + 0.5, seam_widths[:, s], options, style, s, reveal)
        for s in range(sampled.points.shape[1])
    ]
    parent = {"ty": 3, "nm": "sketch", "ind": 1, **_layer_timing(count)}
    strokes = [
        {
            "ty": 4,
            "nm": stroke_name(s, len(groups)),
            "ind": s + 2,
            "parent": 1,
            **_layer_timing(count),
            "shapes": [group],
        }
        for s, group in enumerate(groups)
    ]
    # Lottie draws its first layer on top: the last stroke comes first, as SVG paints it last.
    layers = [parent, *reversed(strokes)]
    if style.background is not None:
        layers.append(_background(style.background, width, height, count))
    return {
        "v": "5.7.0",
        "nm": "dmt sketch",
        "fr": fps,
        "ip": 0,
        "op": count,
        "w": width,
        "h": height,
        "layers": layers,
    }


def _stroke_group(
    points: np.ndarray,
    widths: np.ndarray,
    options: LottieOptions,
    style: Style,
    s: int,
    reveal: Reveal | None,
) -> dict[str, Any]:
    """Stroke ``s``'s group: its path (``points`` (K, P, 2), Lottie pixels), its draw-on
    trim where there is a reveal, its stroke (``widths`` (K,)) and an identity transform."""
    precision, hold = options.precision, options.hold
    placed = placed_keyframes(points, options)
    shapes = [[bezier_shape(value, precision)] for value in placed.values]
    path = {"a": 1, "k": keyframe_list(shapes, placed, hold, False)}
    rounded = np.round(widths.astype(np.float64), precision)
    width_property: dict[str, Any]
    if np.all(rounded == rounded[0]):  # a width that never changes needs no keyframes
        width_property = {"a": 0, "k": _number(rounded[0])}
    else:
        placed = placed_keyframes(widths[:, None, None], options)
        values = [[_number(value[0, 0])] for value in placed.values]
        width_property = {"a": 1, "k": keyframe_list(values, placed, hold, True)}
    colour = [_number(round(c / 255, 4)) for c in style.colours[s]] + [1]
    ink = {
        "ty": "st",
        "nm": "ink",
        "c": {"a": 0, "k": colour},
        "o": {"a": 0, "k": _number(round(100 * style.opacity, 2))},
        "w": width_property,
        "lc": CAPS[style.cap],
        "lj": JOINS[style.join],
        **({"ml": 4} if style.join == "miter" else {}),
    }
    transform = {
        "ty": "tr",
        "a": {"a": 0, "k": [0, 0]},
        "p": {"a": 0, "k": [0, 0]},
        "s": {"a": 0, "k": [100, 100]},
        "r": {"a": 0, "k": 0},
        "o": {"a": 0, "k": 100},
    }
    trim = [] if reveal is None else [draw_on(reveal, s)]
    items = [{"ty": "sh", "nm": "path", "ks": path}, *trim, ink, transform]
    return {"ty": "gr", "nm": "stroke", "it": items}


def _background(colour: tuple[int, int, int], width: int, height: int, count: int) -> dict:
    """A solid layer of the page's colour under the strokes."""
    return {
        "ty": 1,
        "nm": "background",
        "ind": 0,
        "sc": hex_colour(colour),
        "sw": width,
        "sh": height,
        **_layer_timing(count),
    }


def draw_on(reveal: Reveal, s: int) -> dict[str, Any]:
    """Stroke ``s``'s trim path (``tm``): its end going linearly from 0 % of the path at the
    reveal's start to 100 % at its end, then held (the whole path, as without a reveal)."""
    linear = {"o": {"x": [0], "y": [0]}, "i": {"x": [1], "y": [1]}}
    start, end = (_number(round(float(v), 4)) for v in (reveal.starts[s], reveal.ends[s]))
    return {
        "ty": "tm",
        "nm": "draw-on",
        "s": {"a": 0, "k": 0},
        "e": {"a": 1, "k": [{"t": start, "s": [0], **linear}, {"t": end, "s": [100]}]},
        "o": {"a": 0, "k": 0},
        "m": 1,
    }


def _layer_timing(count: int) -> dict[str, Any]:
    """A layer's in and out points over the whole animation and its identity transform."""
    transform = {
        "a": {"a": 0, "k": [0, 0]},
        "p": {"a": 0, "k": [0, 0]},
        "s": {"a": 0, "k": [100, 100]},
        "r": {"a": 0, "k": 0},
        "o": {"a": 0, "k": 100},
    }
    return {"ip": 0, "op": count, "st": 0, "ks": transform}


class LottieExporter(DrawingExporter):
    """Lottie JSON; see the module."""

    name: ClassVar[str] = "lottie"
    summary: ClassVar[str] = "Lottie JSON (lottie-web, Bodymovin), keyframes fitted to the motion"
    suffix: ClassVar[str] = ".json"
    Options: ClassVar[type] = LottieOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        def render(options: LottieOptions) -> bytes:
            return lottie_json(animation, fps, options).encode("utf-8")

        write_within_budget(path, self.options, render)


def lottie_json(animation: SketchAnimation, fps: float, options: LottieOptions) -> str:
    """:func:`lottie_document` as the compact JSON text the exporters write."""
    return json.dumps(lottie_document(animation, fps, options), separators=(",", ":"))
