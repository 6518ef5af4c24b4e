"""Readers the exporter contract uses for outputs whose format it knows, when the plugin's test
class does not override ``read_back``: what a file says about its frames, canvas and duration,
and where it draws its first frame.

Known: ``.dmt``; Lottie (``.json``, ``.lottie``, Telegram's gzipped ``.tgs``); SVG (a file,
animated with SMIL or not); GIF; MP4; and folders of numbered PNG or SVG frames. Vector formats
put pixel (i, j) over [i, i + 1) x [j, j + 1); the points read here are converted to dmt's
(pixel centres at integers) by subtracting 0.5.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ElementTree
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: Vector formats' pixel corners are at integers, dmt's pixel centres: add this to read them.
CORNER_TO_CENTRE = -0.5
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_SVG = "{http://www.w3.org/2000/svg}"


@dataclass(frozen=True)
class ReadBack:
    """What an exporter's output says about itself (see :meth:`ExporterContract.read_back`).

    Attributes:
        frames: the number of frames in the output (``None`` if the format has no frames).
        canvas_size: (W, H) the output declares (``None`` if it declares none).
        duration: seconds the output lasts, if it says.
        points: (S, P, 2) float control points of the first frame in dmt's pixels, for vector
            formats (``None`` where not read).
        first_image: (H, W) float ink of the first frame in [0, 1] (1 = black), for raster
            formats (``None`` where not read).
    """

    frames: int | None
    canvas_size: tuple[int, int] | None
    duration: float | None = None
    points: np.ndarray | None = None
    first_image: np.ndarray | None = None


def read_known(path: Path) -> ReadBack | None:
    """The kit's reading of ``path``, or ``None`` for a format it does not know."""
    if path.is_dir():
        return _read_folder(path)
    reader = _READERS.get(path.suffix.lower())
    return reader(path) if reader is not None else None


def _read_dmt(path: Path) -> ReadBack:
    from dmt_core.data.animation import SketchAnimation

    animation = SketchAnimation.load(path)
    points = animation.control_points(0.0)[0]
    return ReadBack(None, animation.canvas_size, animation.duration, points)


def _read_lottie_json(path: Path) -> ReadBack | None:
    document = json.loads(path.read_text(encoding="utf-8"))
    return _lottie(document) if isinstance(document, dict) and "fr" in document else None


def _read_tgs(path: Path) -> ReadBack:
    """A Telegram sticker: a gzipped Lottie document."""
    import gzip

    return _lottie(json.loads(gzip.decompress(path.read_bytes())))


def _read_dotlottie(path: Path) -> ReadBack | None:
    with zipfile.ZipFile(path) as archive:
        manifest = json.loads(archive.read("manifest.json"))
        name = f"a/{manifest['animations'][0]['id']}.json"
        return _lottie(json.loads(archive.read(name)))


def _lottie(document: dict[str, Any]) -> ReadBack:
    frames = round(document["op"] - document["ip"])
    points = None
    layers = document.get("layers", [])
    if layers and all(_identity_transform(layer.get("ks", {})) for layer in layers):
        # Lottie lists its layers top first: in painting order they are the other way round.
        paths = [p for layer in layers[::-1] for p in _lottie_paths(layer.get("shapes", []))]
        points = np.array(paths, np.float64) + CORNER_TO_CENTRE if paths else None
    size = (int(document["w"]), int(document["h"]))
    return ReadBack(frames, size, frames / float(document["fr"]), points)


def _identity_transform(ks: dict[str, Any]) -> bool:
    """A Lottie transform that moves nothing (static anchor = position, 100% scale, no turn)."""

    def value(key: str, default: Any) -> Any:
        prop = ks.get(key, {"a": 0, "k": default})
        return prop.get("k") if prop.get("a", 0) == 0 else None

    anchor, position = value("a", [0, 0]), value("p", [0, 0])
    return (
        anchor is not None
        and position is not None
        and list(anchor[:2]) == list(position[:2])
        and list(value("s", [100, 100]) or [])[:2] == [100, 100]
        and value("r", 0) == 0
    )


def _lottie_paths(shapes: list[dict[str, Any]]) -> list[list[list[float]]]:
    """Each path's first-frame cubic control points, in drawing order (groups recursed)."""
    found = []
    for shape in shapes:
        if shape.get("ty") == "gr":
            found += _lottie_paths(shape.get("it", []))
        elif shape.get("ty") == "sh":
            ks = shape["ks"]
            bezier = ks["k"][0]["s"][0] if ks.get("a", 0) else ks["k"]
            vertices, ins, outs = (np.asarray(bezier[k], float) for k in ("v", "i", "o"))
            points = [vertices[0]]
            for k in range(1, len(vertices)):
                points += [vertices[k - 1] + outs[k - 1], vertices[k] + ins[k], vertices[k]]
            found.append([list(p) for p in points])
    return found


def _read_svg(path: Path) -> ReadBack:
    root = ElementTree.parse(path).getroot()
    size = _svg_size(root)
    duration = None
    paths = []
    for element in root.iter(f"{_SVG}path"):
        data = element.get("d", "")
        for animate in element.iter(f"{_SVG}animate"):
            if animate.get("attributeName") == "d":
                data = animate.get("values", data).split(";")[0]
                duration = duration or _seconds(animate.get("dur", ""))
        paths.append(_path_points(data))
    shapes = {len(p) for p in paths}
    points = np.array(paths) + CORNER_TO_CENTRE if len(shapes) == 1 and paths else None
    frames = root.get("data-frames")
    return ReadBack(int(frames) if frames else None, size, duration, points)


def _svg_size(root: ElementTree.Element) -> tuple[int, int] | None:
    box = root.get("viewBox")
    if box is None:
        return None
    _, _, width, height = (float(v) for v in box.replace(",", " ").split())
    return round(width), round(height)


def _seconds(text: str) -> float | None:
    if text.endswith("ms"):
        return float(text[:-2]) / 1000
    return float(text[:-1]) if text.endswith("s") else None


def _path_points(data: str) -> list[list[float]]:
    """An ``M x y C ...`` path's control points (absolute coordinates only)."""
    if re.search(r"[a-zA-BD-LN-Z]", data):
        raise ValueError(f"the kit reads absolute M/C paths only, got {data[:40]!r}")
    numbers = [float(n) for n in _NUMBER.findall(data)]
    return [numbers[k : k + 2] for k in range(0, len(numbers), 2)]


def _read_gif(path: Path) -> ReadBack:
    from PIL import Image

    with Image.open(path) as image:
        frames, size = image.n_frames, image.size
        duration = 0.0
        for index in range(frames):
            image.seek(index)
            duration += image.info.get("duration", 0) / 1000
        image.seek(0)
        first = _ink(np.asarray(image.convert("RGB")))
    return ReadBack(frames, size, duration or None, None, first)


def _read_mp4(path: Path) -> ReadBack:
    import cv2

    capture = cv2.VideoCapture(str(path))
    try:
        frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        fps = capture.get(cv2.CAP_PROP_FPS)
        width, height = (
            int(capture.get(p)) for p in (cv2.CAP_PROP_FRAME_WIDTH, cv2.CAP_PROP_FRAME_HEIGHT)
        )
        size = (width, height)
        ok, first = capture.read()
    finally:
        capture.release()
    image = _ink(first[..., ::-1]) if ok else None
    return ReadBack(frames, size, frames / fps if fps else None, None, image)


def _read_folder(path: Path) -> ReadBack | None:
    for suffix in (".png", ".svg"):
        files = sorted(path.glob(f"*{suffix}"))
        if files:
            first = _READERS[suffix](files[0])
            if first is None:
                return None
            return ReadBack(len(files), first.canvas_size, None, first.points, first.first_image)
    return None


def _read_png(path: Path) -> ReadBack:
    from PIL import Image

    with Image.open(path) as image:
        return ReadBack(1, image.size, None, None, _ink(np.asarray(image.convert("RGB"))))


def _ink(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 -> (H, W) float ink in [0, 1] (1 = black, 0 = white paper)."""
    return 1 - rgb.astype(np.float64).mean(-1) / 255


_READERS = {
    ".dmt": _read_dmt,
    ".json": _read_lottie_json,
    ".lottie": _read_dotlottie,
    ".tgs": _read_tgs,
    ".svg": _read_svg,
    ".gif": _read_gif,
    ".mp4": _read_mp4,
    ".png": _read_png,
}
