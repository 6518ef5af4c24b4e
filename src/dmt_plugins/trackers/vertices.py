"""The ``vertices`` tracker: exact tracks of a 3D animation, from its projected vertices.

For a rendered 3D animation (paper 4.4) there is nothing to estimate: the renderer knows where
every vertex lands in every frame. This tracker reads that record (``-O tracker.file=PATH``) and
returns it as :class:`Tracks` for the rendered frames given as the video. Formats (details in
docs/formats.md):

- ``.npz``: ``positions`` (T, N, 2) pixels and optional ``visible`` (T, N); or ``world``
  (T, N, 3) with a 3 x 4 ``camera`` projection matrix, projected here (points behind the camera
  are invisible). Optional ``pixel_origin`` ("centre" or "corner"), ``size`` (W, H) and ``fps``.
- ``.csv``: a header and one row per (frame, point): ``frame,point,x,y[,visible]``.
- ``.json``: an object with the npz keys as nested lists.

``pixel_origin = "corner"`` means pixel (i, j) spans [i, i + 1) (renderers, SVG); dmt puts pixel
centres at integers, so such files are shifted by -0.5 on reading. The shared render files say
so in their ``coord_convention`` text, which is recognised.
"""

from __future__ import annotations

import csv
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np

from dmt_core.data.archive import read_arrays, size_text
from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.tracks import Tracks
from dmt_core.data.video import Video
from dmt_core.errors import DmtError, FormatError, InputError
from dmt_core.plugin.interfaces import BaseTracker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback, ProgressStage
from dmt_plugins.trackers.common import inside


@dataclass(frozen=True)
class VertexOptions:
    file: Path | None = option(None, "vertex projection file (.npz, .csv or .json)")
    pixel_origin: Literal["auto", "centre", "corner"] = option(
        "auto", "where the file puts pixel (0, 0): at its centre or its top-left corner"
    )
    points: int = option(0, "keep this many vertices, chosen at random (0: all)", minimum=0)
    file_scale: float = option(
        0.0, "factor from file pixels to video pixels (0: from the file's size)", minimum=0
    )
    seed: int = option(0, "seed of the vertex subsampling")


@dataclass(frozen=True)
class VertexRecord:
    """What a vertex file holds, in its own pixels."""

    positions: np.ndarray  # (T, N, 2)
    visible: np.ndarray  # (T, N)
    corner_origin: bool | None  # None: the file does not say
    size: tuple[int, int] | None
    fps: float | None


#: Most (frame, point) cells a CSV vertex table may span (a 1.6 GB position array).
MAX_TABLE = 200_000_000
#: Largest CSV or JSON vertex file (about 8 million CSV rows; Python holds a parsed row in some
#: 20 times its text, so a larger table belongs in an .npz).
MAX_TEXT_BYTES = 256 * 2**20


def read_vertex_file(path: Path) -> VertexRecord:
    """Parse a vertex projection file (see the module). Raises InputError / FormatError."""
    if not path.is_file():
        raise InputError(f"vertex file {str(path)!r} does not exist")
    where = f"vertex file {str(path)!r}"
    suffix = path.suffix.lower()
    size = path.stat().st_size
    if suffix in (".csv", ".json") and size > MAX_TEXT_BYTES:
        raise FormatError(
            f"{where} is {size_text(size)}; dmt reads {suffix} vertex files of at most "
            f"{size_text(MAX_TEXT_BYTES)}: save larger ones as .npz"
        )
    try:
        if suffix == ".npz":
            data = read_arrays(path, where)
        elif suffix == ".json":
            loaded = json.loads(path.read_text())
            if not isinstance(loaded, dict):
                raise FormatError(f"{where}: the JSON must be an object of named arrays")
            data = {k: np.asarray(v) for k, v in loaded.items()}
        elif suffix == ".csv":
            data = _read_csv(path)
        else:
            raise FormatError(f"{where}: unknown format {suffix!r}; use .npz, .csv or .json")
    except (zipfile.BadZipFile, OSError, json.JSONDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"{where} cannot be read: {error}") from None
    except RecursionError:
        raise FormatError(f"{where}: the JSON nests deeper than any vertex file") from None
    except (ValueError, TypeError, KeyError) as error:  # rows with missing or odd fields
        if isinstance(error, DmtError):
            raise
        raise FormatError(f"{where}: {error}") from None
    try:
        return _record(data, where)
    except (ValueError, TypeError, IndexError, OverflowError) as error:
        if isinstance(error, FormatError):
            raise
        raise FormatError(f"{where}: {error}") from None


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="", encoding="utf-8") as stream:
        rows = list(csv.DictReader(stream))
    if not rows or not {"frame", "point", "x", "y"} <= set(rows[0]):
        raise ValueError("needs a header with frame,point,x,y[,visible]")
    frame = np.array([int(r["frame"]) for r in rows])
    point = np.array([int(r["point"]) for r in rows])
    if frame.min() < 0 or point.min() < 0:
        raise ValueError("frame and point numbers must be >= 0")
    if (frame.max() + 1) * (point.max() + 1) > MAX_TABLE:
        raise ValueError(
            f"frame {frame.max()} x point {point.max()} would need more than {MAX_TABLE:.0e} "
            "positions; number frames and points from 0"
        )
    positions = np.full((frame.max() + 1, point.max() + 1, 2), np.nan, np.float32)
    positions[frame, point] = [[float(r["x"]), float(r["y"])] for r in rows]
    data = {"positions": positions}
    if "visible" in rows[0]:
        visible = np.zeros(positions.shape[:2], bool)
        visible[frame, point] = [r["visible"].strip().lower() in ("1", "true") for r in rows]
        data["visible"] = visible
    return data


def _record(data: dict[str, np.ndarray], where: str) -> VertexRecord:
    if "positions" in data:
        positions = np.asarray(data["positions"], np.float64)
        if positions.ndim != 3 or positions.shape[-1] != 2:
            raise FormatError(f"{where}: positions must be (T, N, 2), got {positions.shape}")
        front = np.ones(positions.shape[:2], bool)
    elif "world" in data and "camera" in data:
        world = np.asarray(data["world"], np.float64)
        camera = np.asarray(data["camera"], np.float64)
        if world.ndim != 3 or world.shape[-1] != 3 or camera.shape != (3, 4):
            raise FormatError(
                f"{where}: world must be (T, N, 3) and camera (3, 4), "
                f"got {world.shape} and {camera.shape}"
            )
        homogeneous = np.concatenate([world, np.ones((*world.shape[:2], 1))], -1) @ camera.T
        depth = homogeneous[..., 2]
        front = depth > 0
        positions = homogeneous[..., :2] / np.where(front, depth, 1.0)[..., None]
    else:
        raise FormatError(
            f"{where} needs 'positions' (T, N, 2) or 'world' (T, N, 3) + 'camera' (3, 4)"
        )
    visible = front & np.isfinite(positions).all(-1)
    if "visible" in data:
        given = np.asarray(data["visible"])
        if given.shape != visible.shape:
            raise FormatError(f"{where}: visible must be {visible.shape}, got {given.shape}")
        visible &= given.astype(bool)
    corner = None
    origin = data.get("pixel_origin")
    if origin is not None:
        text = str(np.asarray(origin).reshape(-1)[0])
        if text not in ("centre", "corner"):
            raise FormatError(f"{where}: pixel_origin must be 'centre' or 'corner', got {text!r}")
        corner = text == "corner"
    elif "coord_convention" in data and "[i,i+1)" in str(data["coord_convention"]):
        corner = True
    size: tuple[int, int] | None = None
    if "size" in data:
        stated = tuple(int(v) for v in np.asarray(data["size"]).reshape(-1))[:2]
        if len(stated) != 2 or min(stated) < 1:
            raise FormatError(f"{where}: size must be (width, height), got {stated}")
        size = (stated[0], stated[1])
    fps = float(np.asarray(data["fps"]).reshape(-1)[0]) if "fps" in data else None
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise FormatError(f"{where}: fps must be positive, got {fps}")
    return VertexRecord(positions, visible, corner, size, fps)


class VertexTracker(BaseTracker):
    """Exact tracks from a 3D animation's vertex projections (see the module)."""

    name: ClassVar[str] = "vertices"
    summary: ClassVar[str] = (
        "exact tracks from a 3D animation's projected vertices (npz, CSV or JSON file)"
    )
    Options: ClassVar[type] = VertexOptions

    def track(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        queries: np.ndarray | None = None,
        masks: np.ndarray | None = None,
        progress: ProgressCallback | None = None,
    ) -> Tracks:
        o = self.options
        if o.file is None:
            raise InputError("tracker 'vertices' needs its file: -O tracker.file=PATH")
        record = read_vertex_file(Path(o.file))
        first, stop = frames.bounds(len(video), repr(str(video.path)))
        if record.positions.shape[0] < stop:
            raise InputError(
                f"vertex file {str(o.file)!r} has {record.positions.shape[0]} frames; the video "
                f"has {len(video)} (frames {first}:{stop} used): they must match"
            )
        with ProgressStage(progress, "tracking", total=1) as stage:
            positions = record.positions[first:stop].copy()
            visible = record.visible[first:stop].copy()
            corner = (
                record.corner_origin if o.pixel_origin == "auto" else o.pixel_origin == "corner"
            )
            if corner:
                positions -= 0.5
            factor = o.file_scale or (video.size[0] / record.size[0] if record.size else 1.0)
            positions = (positions + 0.5) * factor - 0.5
            if queries is not None:
                positions, visible = _select(positions, visible, queries, first)
            elif o.points and o.points < positions.shape[1]:
                keep = np.sort(
                    np.random.default_rng(o.seed).choice(
                        positions.shape[1], o.points, replace=False
                    )
                )
                positions, visible = positions[:, keep], visible[:, keep]
            visible &= inside(positions, video.size)
            stage.advance()
        return Tracks(positions.astype(np.float32), visible, video.fps, video.size, first)


def _select(
    positions: np.ndarray, visible: np.ndarray, queries: np.ndarray, first: int
) -> tuple[np.ndarray, np.ndarray]:
    """The vertex nearest each query (t, x, y) on the query's frame, in query order."""
    from scipy.spatial import cKDTree

    query = np.asarray(queries, np.float64).reshape(-1, 3)
    chosen = np.empty(len(query), int)
    for frame in np.unique(query[:, 0].round().astype(int)):
        rows = np.flatnonzero(query[:, 0].round() == frame)
        local = frame - first
        if not 0 <= local < positions.shape[0]:
            raise InputError(f"query frame {frame} is outside the tracked range")
        known = np.flatnonzero(np.isfinite(positions[local]).all(-1))
        _, nearest = cKDTree(positions[local, known]).query(query[rows, 1:])
        chosen[rows] = known[nearest]
    return positions[:, chosen], visible[:, chosen]
