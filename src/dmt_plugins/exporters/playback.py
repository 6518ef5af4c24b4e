"""What a player shows at each output frame of dmt's Lottie and animated-SVG files, read from
the file itself: its keyframes and their easing interpolated the way the formats define it.

Used to measure an export's real error against the exact animation (the benchmark, the tests),
never by the exporters, so a fitting mistake shows up here. Reads the files dmt writes (a
shape layer per stroke, one open path and one width in it; SMIL ``discrete`` or ``spline``
timing), not arbitrary Lottie or SVG.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dmt_plugins.exporters.keyframes import Easing

SVG = "{http://www.w3.org/2000/svg}"


@dataclass(frozen=True)
class Played:
    """An export as played, at its output frames.

    Attributes:
        points: (K, S, P, 2) control points in dmt pixels (centres at integers).
        widths: (K, S) stroke widths in pixels.
    """

    points: np.ndarray
    widths: np.ndarray


def play_lottie(path: Path) -> Played:
    """Every frame ``ip`` ... ``op - 1`` of a dmt Lottie file."""
    document = json.loads(Path(path).read_text())
    frames = np.arange(document["ip"], document["op"], dtype=np.float64)
    points, widths = [], []
    # One layer per stroke, listed top first: the painting order is the other way round.
    strokes = [layer for layer in document["layers"][::-1] if layer["ty"] == 4]
    for group in (shape for layer in strokes for shape in layer["shapes"]):
        items = {item["ty"]: item for item in group["it"]}
        shapes = _lottie_property(items["sh"]["ks"], frames, _bezier_points)
        points.append(shapes)
        widths.append(_lottie_property(items["st"]["w"], frames, np.asarray)[:, 0])
    return Played(np.stack(points, axis=1) - 0.5, np.stack(widths, axis=1))


def _bezier_points(shape: list[dict[str, Any]]) -> np.ndarray:
    """A Lottie shape value (one open bezier) -> (P, 2) control points (Lottie pixels)."""
    (bezier,) = shape
    v, i, o = (np.asarray(bezier[key], dtype=np.float64) for key in ("v", "i", "o"))
    points = [v[0]]
    for j in range(1, len(v)):
        points += [v[j - 1] + o[j - 1], v[j] + i[j], v[j]]
    return np.stack(points)


def _lottie_property(prop: dict[str, Any], frames: np.ndarray, value: Any) -> np.ndarray:
    """A property's value at each of ``frames``: held, or eased between keyframes."""
    if not prop["a"]:
        return _played(np.zeros(1), np.asarray(value(prop["k"]), np.float64)[None], [None], frames)
    keys = prop["k"]
    times = np.array([key["t"] for key in keys], dtype=np.float64)
    values = np.stack([np.asarray(value(key["s"]), dtype=np.float64) for key in keys])
    easings = [None if key.get("h") or "o" not in key else _lottie_easing(key) for key in keys]
    return _played(times, values, easings, frames)


def _lottie_easing(key: dict[str, Any]) -> Easing:
    def first(v: Any) -> float:
        return float(v[0] if isinstance(v, list) else v)

    return Easing(
        first(key["o"]["x"]), first(key["o"]["y"]), first(key["i"]["x"]), first(key["i"]["y"])
    )


def play_svg(path: Path, at: np.ndarray | None = None) -> Played:
    """Every output frame (``data-frames`` of them, else one per keyTime) of a dmt animated
    SVG: frame k at time k / K of the loop's duration, or, for ``discrete`` timing, in the
    middle of its interval (its keyTime is rounded, so at k / K exactly a player may still show
    frame k - 1). With ``at`` (M,), at those fractions of the loop's duration instead."""
    root = ElementTree.parse(path).getroot()
    if at is None:
        written = root.get("data-frames")
        if written is None:  # written before data-frames: discrete, a keyTime every frame
            first = root.find(f".//{SVG}animate")
            count = len(_required(first, "keyTimes").split(";"))
        else:
            count = int(written)
        at = np.arange(count) / count
    points, widths = [], []
    for element in root.iter(f"{SVG}path"):
        animations = {a.get("attributeName"): a for a in element.findall(f"{SVG}animate")}
        points.append(
            _svg_attribute(_required(element, "d"), animations.get("d"), at, _path_points)
        )
        stroke = animations.get("stroke-width")
        width = _svg_attribute(
            _required(element, "stroke-width"), stroke, at, lambda text: np.array([float(text)])
        )
        widths.append(width[:, 0])
    return Played(np.stack(points, axis=1) - 0.5, np.stack(widths, axis=1))


def _required(element: ElementTree.Element | None, name: str) -> str:
    """The attribute ``name`` of ``element``; a ValueError naming it where either is missing."""
    value = None if element is None else element.get(name)
    if value is None:
        raise ValueError(f"the SVG has no {name!r} attribute where dmt writes one")
    return value


def _path_points(data: str) -> np.ndarray:
    """``M x y C x y x y x y ...`` -> (P, 2) control points (SVG pixels)."""
    return np.array([float(n) for n in re.findall(r"-?[\d.]+(?:e-?\d+)?", data)]).reshape(-1, 2)


def _svg_attribute(static: str, animate: Any, at: np.ndarray, parse: Any) -> np.ndarray:
    """An attribute's value at loop fractions ``at``: its own value, or its ``<animate>``."""
    if animate is None:
        return _played(np.zeros(1), parse(static)[None], [None], at)
    values = np.stack([parse(v) for v in _required(animate, "values").split(";")])
    times = np.array([float(t) for t in _required(animate, "keyTimes").split(";")])
    if animate.get("calcMode") == "discrete":
        return _played(times, values, [None] * len(times), at + 0.5 / len(at))
    splines: list[Easing | None] = [
        Easing(*map(float, s.split())) for s in _required(animate, "keySplines").split(";")
    ]
    return _played(times, values, splines, at)


def _played(
    times: np.ndarray, values: np.ndarray, easings: list[Easing | None], at: np.ndarray
) -> np.ndarray:
    """Keyframed ``values`` (M, ...) at ``times`` (M,), read at ``at``: from keyframe j eased
    to j + 1 by ``easings[j]``, or held where that is None and from the last keyframe on."""
    out = np.empty((len(at), *values.shape[1:]))
    for n, time in enumerate(at):
        j = int(np.clip(np.searchsorted(times, time, side="right") - 1, 0, len(times) - 1))
        easing = easings[j] if j < len(times) - 1 else None
        if easing is None:
            out[n] = values[j]
            continue
        fraction = (time - times[j]) / (times[j + 1] - times[j])
        out[n] = values[j] + easing.progress(np.array([fraction]))[0] * (values[j + 1] - values[j])
    return out
