"""The ``lottie`` exporter: Lottie JSON (plays in lottie-web, After Effects' Bodymovin format).

One shape layer; one group per stroke holding an animated path (``sh``) and an animated stroke
(``st``: black, round caps and joins). Keyframes at every output frame, linear (``i``/``o`` on
every keyframe but the last, which lottie-web needs to draw at all) or held (``h``). Vertices are
the cubic chain's on-curve points with their in/out tangents relative to them, in Lottie's pixel
convention (dmt's coordinates + 0.5), rounded to ``precision`` decimals.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from dmt_core.animation import SketchAnimation
from dmt_core.atomic import atomic_path
from dmt_core.interfaces import BaseExporter
from dmt_core.options import option
from dmt_plugins.exporters.frames import sample

LINEAR_IN = {"x": 1, "y": 1}
LINEAR_OUT = {"x": 0, "y": 0}


@dataclass(frozen=True)
class LottieOptions:
    precision: int = option(3, "decimals kept in coordinates and widths", minimum=0, maximum=6)
    hold: bool = option(False, "hold each frame (step) instead of interpolating linearly")


def bezier_shape(points: np.ndarray, precision: int) -> dict[str, Any]:
    """A Lottie bezier for one (P, 2) cubic chain (Lottie pixels)."""
    anchors = points[::3]
    count = len(anchors)
    ins = np.zeros_like(anchors)
    outs = np.zeros_like(anchors)
    for j in range(count):
        if j > 0:
            ins[j] = points[3 * j - 1] - points[3 * j]
        if j < count - 1:
            outs[j] = points[3 * j + 1] - points[3 * j]

    def r(a: np.ndarray) -> list[list[float]]:
        # Round in float64: float32 values would print as 12.350000381469727.
        return [[_number(v) for v in row] for row in np.round(a.astype(np.float64), precision)]

    return {"c": False, "v": r(anchors), "i": r(ins), "o": r(outs)}


def _number(value: float) -> float | int:
    """A JSON-compact number: integral values without the '.0'."""
    value = float(value)
    return int(value) if value.is_integer() else value


def keyframes(values: list[Any], hold: bool, scalar: bool) -> list[dict[str, Any]]:
    frames = []
    for t, value in enumerate(values):
        frame: dict[str, Any] = {"t": t, "s": value}
        if t < len(values) - 1:
            if hold:
                frame["h"] = 1
            elif scalar:
                frame["i"], frame["o"] = {"x": [1], "y": [1]}, {"x": [0], "y": [0]}
            else:
                frame["i"], frame["o"] = dict(LINEAR_IN), dict(LINEAR_OUT)
        frames.append(frame)
    return frames


def lottie_document(
    animation: SketchAnimation, fps: float, precision: int, hold: bool
) -> dict[str, Any]:
    sampled = sample(animation, fps)
    count = sampled.frames
    width, height = animation.canvas_size
    points = sampled.points + 0.5
    groups = []
    for s in range(points.shape[1]):
        shapes = [[bezier_shape(points[k, s], precision)] for k in range(count)]
        widths = [[_number(round(float(sampled.widths[k, s]), precision))] for k in range(count)]
        # A width that never changes needs no keyframes.
        width_property = (
            {"a": 0, "k": widths[0][0]}
            if all(w == widths[0] for w in widths)
            else {"a": 1, "k": keyframes(widths, hold, True)}
        )
        groups.append(
            {
                "ty": "gr",
                "nm": f"stroke {s}",
                "it": [
                    {"ty": "sh", "nm": "path", "ks": {"a": 1, "k": keyframes(shapes, hold, False)}},
                    {
                        "ty": "st",
                        "nm": "ink",
                        "c": {"a": 0, "k": [0, 0, 0, 1]},
                        "o": {"a": 0, "k": 100},
                        "w": width_property,
                        "lc": 2,
                        "lj": 2,
                    },
                    {
                        "ty": "tr",
                        "a": {"a": 0, "k": [0, 0]},
                        "p": {"a": 0, "k": [0, 0]},
                        "s": {"a": 0, "k": [100, 100]},
                        "r": {"a": 0, "k": 0},
                        "o": {"a": 0, "k": 100},
                    },
                ],
            }
        )
    transform = {
        "a": {"a": 0, "k": [0, 0]},
        "p": {"a": 0, "k": [0, 0]},
        "s": {"a": 0, "k": [100, 100]},
        "r": {"a": 0, "k": 0},
        "o": {"a": 0, "k": 100},
    }
    layer = {
        "ty": 4,
        "nm": "sketch",
        "ind": 1,
        "ip": 0,
        "op": count,
        "st": 0,
        "ks": transform,
        "shapes": groups,
    }
    return {
        "v": "5.7.0",
        "nm": "dmt sketch",
        "fr": fps,
        "ip": 0,
        "op": count,
        "w": width,
        "h": height,
        "layers": [layer],
    }


class LottieExporter(BaseExporter):
    """Lottie JSON; see the module."""

    name: ClassVar[str] = "lottie"
    summary: ClassVar[str] = "Lottie JSON animation (lottie-web, Bodymovin), keyframes every frame"
    suffix: ClassVar[str] = ".json"
    Options: ClassVar[type] = LottieOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        document = lottie_document(animation, fps, self.options.precision, self.options.hold)
        with atomic_path(path) as temp:
            Path(temp).write_text(json.dumps(document, separators=(",", ":")), encoding="utf-8")
