"""The ``sticker`` exporter: a Telegram animated sticker (``.tgs``), the sticker preset.

A ``.tgs`` file is a Lottie document, gzipped, with ``"tgs": 1`` at its root, under Telegram's
rules (core.telegram.org/animated_stickers): a 512 x 512 canvas, 60 fps, at most 3 s, looped,
at most 64 KB, and none of the features its players refuse (expressions, masks, effects,
images, solids, texts, 3D layers, merge paths, stars, gradient strokes, repeaters, time
stretching or remapping, auto-orient). The sketch is scaled to fit 512 px (centred), written at
60 fps whatever ``--fps-out`` says, on a transparent page, with the Lottie exporter's options
(style, reveal, tolerance, precision) and a byte budget of 64 KB by default: the tolerance and
the precision are searched until the file fits (:mod:`.budget`). An animation longer than 3 s,
a page colour, or a budget over 64 KB are refused in one line; an animation that does not loop
(``dmt run --loop``) or strokes that leave the canvas get a warning.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import logging
import os
from dataclasses import dataclass
from typing import Any, ClassVar

from dmt_core.data.animation import SketchAnimation
from dmt_core.errors import InputError
from dmt_core.plugin.options import option
from dmt_plugins.exporters.budget import write_within_budget
from dmt_plugins.exporters.frame_based import DrawingExporter
from dmt_plugins.exporters.lottie import LottieOptions, lottie_document

LOG = logging.getLogger("dmt.export")
STICKER_SIZE = 512
STICKER_FPS = 60
MAX_SECONDS = 3.0
MAX_BYTES = 64 * 1024
#: What Telegram's sticker players refuse: layer types (1 solid, 2 image, 5 text), shape
#: items (merge paths, stars, gradient strokes, repeaters) and layer keys (effects, masks,
#: time remapping) by their Lottie names.
FORBIDDEN_LAYERS = {1: "a solid", 2: "an image", 5: "a text layer"}
FORBIDDEN_SHAPES = {
    "mm": "merge paths",
    "sr": "a star",
    "gs": "a gradient stroke",
    "rp": "a repeater",
}
FORBIDDEN_KEYS = {"ef": "layer effects", "masksProperties": "masks", "tm": "time remapping"}


@dataclass(frozen=True)
class StickerOptions(LottieOptions):
    max_bytes: int = option(
        MAX_BYTES,
        "largest file size in bytes (Telegram's limit, 64 KB, at most): coarser keyframes and "
        "fewer decimals until it fits",
        minimum=1,
        maximum=MAX_BYTES,
    )


class StickerExporter(DrawingExporter):
    """A Telegram animated sticker; see the module."""

    name: ClassVar[str] = "sticker"
    summary: ClassVar[str] = "Telegram animated sticker (.tgs): 512 px, 60 fps, <= 3 s, <= 64 KB"
    suffix: ClassVar[str] = ".tgs"
    Options: ClassVar[type] = StickerOptions

    def validate(self) -> None:
        super().validate()
        if self.options.background not in ("auto", "transparent"):
            raise InputError(
                f"a sticker's page is transparent (Telegram refuses solid layers); drop "
                f"background={self.options.background}"
            )

    def check(self, animation: SketchAnimation, fps: float) -> None:
        if animation.duration > MAX_SECONDS + 1e-9:
            raise InputError(
                f"a sticker lasts at most {MAX_SECONDS:g} s and this animation "
                f"{animation.duration:.2f} s; make it from fewer frames (dmt run --frames, or "
                "--loop to keep one cycle)"
            )
        super().check(animation, STICKER_FPS)

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        self.check(animation, fps)
        if not animation.loops:
            LOG.warning(
                "the animation does not loop (dmt run --loop): the sticker jumps "
                "each time it restarts"
            )
        sized = scaled(animation, STICKER_SIZE)
        warn_if_off_canvas(sized)

        def render(options: StickerOptions) -> bytes:
            return tgs_bytes(sticker_document(sized, options))

        write_within_budget(path, self.options, render)


def scaled(animation: SketchAnimation, side: int) -> SketchAnimation:
    """The animation on a ``side`` x ``side`` canvas: scaled to fit it, centred (pixel centres
    kept as centres)."""
    from dmt_core.motion.canvas_path import CanvasPath, carry

    width, height = animation.canvas_size
    longer = max(width, height)
    scale = side / longer
    box = ((side - width * scale) / 2, (side - height * scale) / 2, float(side))
    coefficients = carry(animation.coefficients, animation.basis, CanvasPath.fixed(box), longer)
    return dataclasses.replace(
        animation,
        coefficients=coefficients.astype(animation.coefficients.dtype),
        widths=(animation.widths * scale).astype(animation.widths.dtype),
        canvas_size=(side, side),
    )


def warn_if_off_canvas(animation: SketchAnimation) -> None:
    """Warn where strokes (their polylines, widths included) leave the canvas."""
    from dmt_plugins.exporters.centre_lines import polyline
    from dmt_plugins.exporters.frame_based import sample

    sampled = sample(animation, STICKER_FPS)
    side = animation.canvas_size[0]
    worst = 0.0
    for points, widths in zip(sampled.points, sampled.widths, strict=True):
        for stroke, width in zip(points, widths, strict=True):
            line = polyline(stroke)
            beyond = max(-line.min() - 0.5, line.max() + 0.5 - side) + width / 2
            worst = max(worst, beyond)
    if worst > 0:
        LOG.warning(
            "strokes leave the sticker's canvas by up to %.1f px (Telegram asks that "
            "they stay inside)",
            worst,
        )


def sticker_document(animation: SketchAnimation, options: StickerOptions) -> dict[str, Any]:
    """The Lottie document of a sticker: 60 fps and ``"tgs": 1``."""
    return {"tgs": 1, **lottie_document(animation, STICKER_FPS, options)}


def tgs_bytes(document: dict[str, Any]) -> bytes:
    """A ``.tgs`` file: the compact JSON, gzipped with a fixed timestamp (same bytes each time)."""
    text = json.dumps(document, separators=(",", ":")).encode("utf-8")
    return gzip.compress(text, compresslevel=9, mtime=0)


def sticker_problems(data: bytes) -> list[str]:
    """What a sticker player would refuse in the ``.tgs`` bytes ``data`` (empty: none)."""
    problems = []
    if len(data) > MAX_BYTES:
        problems.append(f"{len(data)} bytes, over {MAX_BYTES}")
    document = json.loads(gzip.decompress(data))
    if document.get("tgs") != 1:
        problems.append('no "tgs": 1')
    if (document.get("w"), document.get("h")) != (STICKER_SIZE, STICKER_SIZE):
        problems.append(f"canvas {document.get('w')} x {document.get('h')}")
    if document.get("fr") != STICKER_FPS:
        problems.append(f"{document.get('fr')} fps")
    if (document["op"] - document["ip"]) / document["fr"] > MAX_SECONDS + 1e-9:
        problems.append(f"{(document['op'] - document['ip']) / document['fr']:.2f} s")
    for layer in document.get("layers", []):
        problems += _layer_problems(layer)
    return problems


def _layer_problems(layer: dict[str, Any]) -> list[str]:
    name = layer.get("nm", "?")
    found = (
        [f"layer {name!r}: {FORBIDDEN_LAYERS[layer['ty']]}"]
        if (layer.get("ty") in FORBIDDEN_LAYERS)
        else []
    )
    found += [f"layer {name!r}: {what}" for key, what in FORBIDDEN_KEYS.items() if key in layer]
    if layer.get("ddd") or layer.get("ao"):
        found.append(f"layer {name!r}: 3D or auto-orient")
    if layer.get("sr", 1) != 1:
        found.append(f"layer {name!r}: time stretching")
    stack = list(layer.get("shapes", []))
    while stack:
        shape = stack.pop()
        if shape.get("ty") in FORBIDDEN_SHAPES:
            found.append(f"layer {name!r}: {FORBIDDEN_SHAPES[shape['ty']]}")
        stack += shape.get("it", [])
    if _has_expression(layer):
        found.append(f"layer {name!r}: an expression")
    return found


def _has_expression(value: Any) -> bool:
    """Whether any animatable property below ``value`` carries an expression (``x``)."""
    if isinstance(value, dict):
        if "x" in value and "k" in value and isinstance(value["x"], str):
            return True
        return any(_has_expression(v) for v in value.values())
    if isinstance(value, list):
        return any(_has_expression(v) for v in value)
    return False
