"""Sparse point tracks: where N points are, frame by frame, and whether they are seen."""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dmt_core.atomic import atomic_path
from dmt_core.checks import check_shape
from dmt_core.errors import FormatError, InputError, ShapeError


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
        size: (W, H) of the frames in pixels.
    """

    positions: np.ndarray
    visible: np.ndarray
    fps: float
    size: tuple[int, int]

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
        positions.setflags(write=False)
        visible.setflags(write=False)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "visible", visible)
        object.__setattr__(self, "fps", fps)
        object.__setattr__(self, "size", size)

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

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Tracks):
            return NotImplemented
        return (
            self.fps == other.fps
            and self.size == other.size
            and np.array_equal(self.visible, other.visible)
            and np.array_equal(self.positions, other.positions, equal_nan=True)
        )

    __hash__ = None  # type: ignore[assignment]

    def save(self, path: str | os.PathLike[str], force: bool = True) -> Path:
        """Write the tracks atomically as ``.npz`` (``tracks``, ``visible``, ``fps``, ``size``)."""
        with atomic_path(path, force=force) as temp, open(temp, "wb") as stream:
            np.savez_compressed(
                stream,
                tracks=self.positions,
                visible=self.visible,
                fps=np.float64(self.fps),
                size=np.asarray(self.size, dtype=np.int64),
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
            file_fps = float(arrays["fps"]) if "fps" in arrays else None
            file_size = tuple(arrays["size"].tolist()) if "size" in arrays else None
            use_fps = fps if fps is not None else file_fps
            use_size = size if size is not None else file_size
            if use_fps is None or use_size is None:
                missing = " and ".join(
                    k for k, v in (("fps", use_fps), ("size", use_size)) if v is None
                )
                raise FormatError(f"{where} does not store {missing}; pass it explicitly")
            tracks = cls(positions, visible, use_fps, use_size)  # type: ignore[arg-type]
            _check_in_frame(tracks, where)
            return tracks
        except (ShapeError, FormatError) as error:
            if where in str(error):
                raise
            raise FormatError(f"{where}: {error}") from None
        except (TypeError, ValueError) as error:
            raise FormatError(f"{where}: {error}") from None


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
    if not file.is_file():
        raise InputError(f"tracks file {str(file)!r} does not exist")
    if not zipfile.is_zipfile(file):
        # np.load would take anything else for a pickle (or a bare .npy).
        raise InputError(
            f"tracks file {str(file)!r} is not an .npz archive; save tracks with numpy.savez"
        )
    try:
        with np.load(file, allow_pickle=False) as archive:
            return {key: archive[key] for key in archive.files}
    except (zipfile.BadZipFile, OSError, EOFError) as error:
        raise InputError(
            f"tracks file {str(file)!r} is not a readable .npz archive: {error}"
        ) from None
    except ValueError as error:
        # numpy raises ValueError for object arrays when pickling is disallowed.
        raise FormatError(
            f"tracks file {str(file)!r} holds data that needs unpickling ({error}); "
            "dmt never unpickles: save plain numeric arrays"
        ) from None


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
