"""Sparse point tracks: where N points are, frame by frame, and whether they are seen."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dmt_core.data.archive import read_arrays
from dmt_core.data.atomic import atomic_path
from dmt_core.errors import FormatError, InputError, ShapeError
from dmt_core.motion.canvas_box import Box, CanvasBox
from dmt_core.shape_checks import check_shape


@dataclass(frozen=True, eq=False)
class Tracks:
    """Point tracks in pixel coordinates.

    Coordinates follow OpenCV: x grows to the right, y downwards, and integer coordinates are
    pixel centres (pixel (i, j) covers [i - 0.5, i + 0.5) x [j - 0.5, j + 0.5)).

    Attributes:
        positions: float32 (T, N, 2), (x, y) of point n in frame t. Entries where the point is not
            visible carry no meaning (they may be NaN); visible entries are finite.
        visible: bool (T, N), True where the point was tracked reliably in that frame.
        fps: frames per second of the clip the tracks belong to (> 0).
        size: (W, H) of the frames in pixels: the video's, or the canvas's (S, S).
        first_frame: the video frame of row 0 (tracks of a frame range start there).
        frame_step: video frames between two rows (a run with ``--stride k`` uses every k-th).
        box: None for video pixels; else the tracks are in canvas pixels and ``box`` is the
            square (x0, y0, side) of the video the canvas shows
            (:mod:`dmt_core.data.placement`), or T such squares, one per row, for a canvas
            that follows the object.
    """

    positions: np.ndarray
    visible: np.ndarray
    fps: float
    size: tuple[int, int]
    first_frame: int = 0
    frame_step: int = 1
    box: Box | tuple[Box, ...] | None = None

    def __post_init__(self) -> None:
        positions = np.asarray(self.positions)
        visible = np.asarray(self.visible)
        bound = check_shape(positions, ("T", "N", 2), "Tracks.positions")
        check_shape(visible, ("T", "N"), "Tracks.visible", bound)
        if not np.issubdtype(positions.dtype, np.floating):
            raise ShapeError(
                "Tracks.positions",
                ("T", "N", 2),
                positions.shape,
                f"dtype must be floating, got {positions.dtype}",
            )
        if visible.dtype != np.bool_:
            raise ShapeError(
                "Tracks.visible",
                ("T", "N"),
                visible.shape,
                f"dtype must be bool, got {visible.dtype}",
            )
        positions = np.ascontiguousarray(positions, dtype=np.float32)
        visible = np.ascontiguousarray(visible)
        bad = ~np.isfinite(positions).all(axis=-1) & visible
        if bad.any():
            t, n = np.argwhere(bad)[0]
            raise FormatError(
                f"Tracks.positions: {int(bad.sum())} visible entries are NaN or infinite "
                f"(first: frame {t}, point {n}); mark them invisible or drop them"
            )
        fps = float(self.fps)
        if not np.isfinite(fps) or fps <= 0:
            raise FormatError(f"Tracks.fps must be a positive number, got {self.fps!r}")
        size = tuple(int(s) for s in np.asarray(self.size).reshape(-1))
        if len(size) != 2 or min(size) <= 0:
            raise FormatError(f"Tracks.size must be (W, H) with positive sizes, got {self.size!r}")
        _check_placement(self.first_frame, self.frame_step, self.box, size, len(positions))
        positions.setflags(write=False)
        visible.setflags(write=False)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "visible", visible)
        object.__setattr__(self, "fps", fps)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "first_frame", int(self.first_frame))
        object.__setattr__(self, "frame_step", int(self.frame_step))
        if self.box is not None:
            object.__setattr__(self, "box", _box_tuple(self.box))

    @property
    def num_frames(self) -> int:
        """T, the number of frames."""
        return int(self.positions.shape[0])

    @property
    def num_points(self) -> int:
        """N, the number of tracked points."""
        return int(self.positions.shape[1])

    def __len__(self) -> int:
        return self.num_frames

    @property
    def video_frames(self) -> np.ndarray:
        """(T,) the video frame of each row."""
        return self.first_frame + self.frame_step * np.arange(self.num_frames)

    @property
    def in_canvas(self) -> bool:
        """True for canvas pixels (a run's own tracks), False for video pixels."""
        return self.box is not None

    def video_positions(
        self, frames: np.ndarray, video_size: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Positions (F, N, 2) float64 in video pixels and visibility (F, N) at the video frames
        ``frames``, whatever pixel frame and range the tracks are stored in.

        Raises:
            InputError: a frame is not covered by the tracks, or video-pixel tracks are of
                another frame size; the message says which and what to do.
        """
        frames = np.asarray(frames, np.int64).reshape(-1)
        rows = (frames - self.first_frame) // self.frame_step
        covered = (
            (frames >= self.first_frame)
            & ((frames - self.first_frame) % self.frame_step == 0)
            & (rows < self.num_frames)
        )
        if not covered.all():
            missing = frames[~covered]
            raise InputError(
                f"the tracks cover video frames {self.describe_frames()} but frame "
                f"{int(missing[0])} is needed ({int(missing.size)} frames missing); track the "
                "frames used (same --frames and --stride, or the whole video)"
            )
        positions = self.positions[rows].astype(np.float64)
        if self.box is not None:
            boxes = np.asarray(self.box, np.float64)
            boxes = boxes[rows, None, :] if boxes.ndim == 2 else boxes  # one per row
            positions = CanvasBox(boxes, self.size[0]).to_video(positions)
        elif tuple(video_size) != self.size:
            raise InputError(
                f"the tracks are for {self.size[0]} x {self.size[1]} frames but the video is "
                f"{video_size[0]} x {video_size[1]}; track this video"
            )
        return positions, self.visible[rows]

    def digest(self) -> str:
        """SHA-256 of the tracks' content and placement (what a checkpoint was made with)."""
        import hashlib

        digest = hashlib.sha256()
        for array in (self.positions, self.visible):
            digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(
            repr((self.fps, self.size, self.first_frame, self.frame_step, self.box)).encode()
        )
        return digest.hexdigest()

    def describe_frames(self) -> str:
        """The video frames covered, e.g. ``10-29`` or ``0-48 every 2nd``."""
        last = self.first_frame + self.frame_step * (self.num_frames - 1)
        step = f" every {self.frame_step}" if self.frame_step > 1 else ""
        return f"{self.first_frame}-{last}{step}"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Tracks):
            return NotImplemented
        return (
            self.fps == other.fps
            and self.size == other.size
            and (self.first_frame, self.frame_step, self.box)
            == (other.first_frame, other.frame_step, other.box)
            and np.array_equal(self.visible, other.visible)
            and np.array_equal(self.positions, other.positions, equal_nan=True)
        )

    # Arrays inside: equal values, no hash (mypy expects a method here).
    __hash__ = None  # type: ignore[assignment]

    def save(self, path: str | os.PathLike[str], force: bool = True) -> Path:
        """Write the tracks atomically as ``.npz``: ``tracks``, ``visible``, ``fps``, ``size``,
        ``first_frame``, ``frame_step`` and, for canvas pixels, ``box`` (docs/formats.md)."""
        placement: dict[str, Any] = {}
        if self.box is not None:
            placement["box"] = np.asarray(self.box, np.float64)
        with atomic_path(path, force=force) as temp, open(temp, "wb") as stream:
            np.savez_compressed(
                stream,
                tracks=self.positions,
                visible=self.visible,
                fps=np.float64(self.fps),
                size=np.asarray(self.size, dtype=np.int64),
                first_frame=np.int64(self.first_frame),
                frame_step=np.int64(self.frame_step),
                **placement,
            )
        return Path(path)

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        fps: float | None = None,
        size: tuple[int, int] | None = None,
    ) -> Tracks:
        """Read tracks from ``.npz``: dmt's own keys or a TAP-Vid-style file.

        dmt files hold ``tracks`` (T, N, 2), ``visible`` (T, N), ``fps`` and ``size``.
        TAP-Vid-style files hold ``points`` (N, T, 2) in pixels and ``occluded`` (N, T), and
        optionally ``frame_indices`` (T,) when only some frames are annotated (the others are
        then marked invisible); ``fps`` and ``size`` are read from the file when present, else
        they must be passed. Arguments given here override the file. Never unpickles anything.

        Raises:
            InputError: the file is missing or not an npz archive.
            FormatError: keys, shapes or values are wrong, with the file name in the message.
        """
        file = Path(path)
        arrays = _read_npz(file)
        where = f"tracks file {str(file)!r}"
        try:
            positions, visible = _positions_and_visible(arrays, where)
            file_fps = float(arrays["fps"]) if "fps" in arrays else None
            file_size = tuple(arrays["size"].tolist()) if "size" in arrays else None
            use_fps = fps if fps is not None else file_fps
            use_size = size if size is not None else file_size
            if use_fps is None or use_size is None:
                missing = " and ".join(
                    k for k, v in (("fps", use_fps), ("size", use_size)) if v is None
                )
                raise FormatError(f"{where} does not store {missing}; pass it explicitly")
            tracks = cls(
                positions,
                visible,
                use_fps,
                use_size,
                **_placement_of(arrays),
            )
            _check_in_frame(tracks, where)
            return tracks
        except (ShapeError, FormatError) as error:
            if where in str(error):
                raise
            raise FormatError(f"{where}: {error}") from None
        except (TypeError, ValueError) as error:
            raise FormatError(f"{where}: {error}") from None


def _check_placement(
    first_frame: int, frame_step: int, box: object, size: tuple, frames: int
) -> None:
    if int(first_frame) < 0 or int(frame_step) < 1:
        raise FormatError(
            f"Tracks: first_frame must be >= 0 and frame_step >= 1, got {first_frame} and "
            f"{frame_step}"
        )
    if box is None:
        return
    values = np.asarray(box, np.float64)
    if values.shape not in ((3,), (frames, 3)):
        raise FormatError(
            f"Tracks.box must be (x0, y0, side) or one per frame ({frames}, 3), got shape "
            f"{values.shape}"
        )
    if not np.isfinite(values).all() or (values[..., 2] <= 0).any():
        raise FormatError(f"Tracks.box must be finite (x0, y0, side) with side > 0, got {box!r}")
    if size[0] != size[1]:
        raise FormatError(f"canvas tracks have a square size, got {size[0]} x {size[1]}")


def _placement_of(arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """first_frame, frame_step and box as a file stores them (older files: video pixels, 0, 1)."""
    found: dict[str, Any] = {}
    for key in ("first_frame", "frame_step"):
        if key in arrays:
            value = np.asarray(arrays[key]).reshape(-1)
            if value.shape != (1,) or not np.issubdtype(value.dtype, np.integer):
                raise FormatError(f"{key} must be one integer, got {value.dtype} {value.shape}")
            found[key] = int(value[0])
    if "box" in arrays:
        found["box"] = _box_tuple(arrays["box"])
    return found


def _box_tuple(box: object) -> Box | tuple[Box, ...]:
    """One box (3,) or a box per frame (T, 3) as tuples of floats (hashable, comparable)."""
    values = np.asarray(box, np.float64)
    if values.ndim == 2:
        rows = tuple((float(x), float(y), float(side)) for x, y, side in values)
        return rows
    x, y, side = (float(v) for v in values.reshape(-1))
    return (x, y, side)


def _check_in_frame(tracks: Tracks, where: str) -> None:
    """Visible points more than a frame outside the frame are tracks of another video or size."""
    size = np.asarray(tracks.size, np.float64)
    seen = tracks.positions[tracks.visible].astype(np.float64)
    far = ((seen < -size) | (seen > 2 * size)).any(-1)
    if far.any():
        x, y = seen[far][0]
        raise FormatError(
            f"{where}: {int(far.sum())} visible points lie far outside the {tracks.size[0]} x "
            f"{tracks.size[1]} frame (e.g. at ({x:.0f}, {y:.0f})); are these tracks of this video, "
            "at its size?"
        )


def _read_npz(file: Path) -> dict[str, np.ndarray]:
    kind = "an .npz archive; save tracks with numpy.savez"
    return read_arrays(file, f"tracks file {str(file)!r}", kind=kind)


def _positions_and_visible(arrays: dict[str, np.ndarray], where: str) -> tuple[Any, np.ndarray]:
    """A tracks file's positions and visibility, dmt's keys or TAP-Vid's; a position that is
    not finite is invisible (and in a dmt file one marked visible is an error).

    Raises:
        FormatError: neither set of keys, or visible positions that are not finite.
    """
    if "tracks" in arrays:
        positions = arrays["tracks"]
        visible = arrays.get("visible")
        if visible is None:
            visible = np.isfinite(positions).all(axis=-1)
    elif "points" in arrays and "occluded" in arrays:
        positions, visible = _from_tapvid(arrays)
    else:
        raise FormatError(
            f"{where} has keys {sorted(arrays)}; expected 'tracks' + 'visible' "
            "(dmt) or 'points' + 'occluded' (TAP-Vid)"
        )
    visible = np.asarray(visible)
    if visible.dtype != np.bool_ and np.isin(visible, (0, 1)).all():
        visible = visible.astype(bool)
    if np.asarray(positions).ndim == 3:
        finite = np.isfinite(np.asarray(positions, np.float64)).all(axis=-1)
        if "tracks" in arrays and "visible" in arrays and finite.shape == visible.shape:
            broken = visible & ~finite
            if broken.any():
                raise FormatError(
                    f"{where}: {int(broken.sum())} positions marked visible are not "
                    "finite (NaN or Inf); mark those points invisible"
                )
        visible = visible & finite
    return positions, visible


def _from_tapvid(arrays: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(arrays["points"], dtype=np.float32)
    occluded = np.asarray(arrays["occluded"]).astype(bool)
    bound = check_shape(points, ("N", "T", 2), "points")
    check_shape(occluded, ("N", "T"), "occluded", bound)
    positions = points.transpose(1, 0, 2)
    visible = ~occluded.T
    if "frame_indices" in arrays:
        indices = np.asarray(arrays["frame_indices"]).astype(np.int64).reshape(-1)
        if indices.shape[0] != positions.shape[0] or (indices < 0).any():
            raise FormatError(
                f"frame_indices must hold {positions.shape[0]} non-negative frame numbers"
            )
        frames = int(indices.max()) + 1
        dense = np.full((frames, positions.shape[1], 2), np.nan, dtype=np.float32)
        dense_visible = np.zeros((frames, positions.shape[1]), dtype=bool)
        dense[indices] = positions
        dense_visible[indices] = visible
        positions, visible = dense, dense_visible
    return positions, visible
