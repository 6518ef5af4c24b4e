"""The result of dmt: a vector sketch animation, and its native ``.dmt`` file format."""

from __future__ import annotations

import io
import json
import os
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dmt_core.data.archive import ArrayArchive, write_member
from dmt_core.data.atomic import atomic_path
from dmt_core.errors import DmtError, FormatError, ShapeError
from dmt_core.motion.bases import LOOPING_BASES, check_basis
from dmt_core.shape_checks import check_shape

FORMAT_NAME = "dmt-sketch-animation"
FORMAT_VERSION = 1
NATIVE_SUFFIX = ".dmt"


@dataclass(frozen=True, eq=False)
class SketchAnimation:
    """S strokes, each a chain of cubic Bezier segments with P = 3k + 1 control points, whose
    control points move along polynomial trajectories in normalised time t in [0, 1].

    Time: t = 0 is the first source frame and t = 1 the last; the animation lasts
    ``duration`` seconds whatever frame rate it is played at (see :meth:`frame_times`). A
    looping animation (a basis of :data:`~dmt_core.motion.bases.LOOPING_BASES`, :attr:`loops`) is
    one cycle: t = 1 is t = 0 again, so its output frames stop one step short of it and the
    frame after the last is the first.

    Attributes:
        coefficients: float (S, P, n + 1, 2) trajectory coefficients in pixels, per stroke, per
            control point, per basis function, (x, y).
        widths: float (F, S) stroke widths in pixels (full width of the drawn line), sampled at
            F times evenly spaced over [0, 1] (normally the source frames) and interpolated
            linearly in between.
        canvas_size: (W, H) of the canvas in pixels.
        duration: length of the animation in seconds (> 0).
        fps: frame rate of the source clip (> 0).
        basis: trajectory basis of ``coefficients``, one of :data:`~dmt_core.motion.bases.BASES`.
        metadata: free JSON-serialisable information (plugin names, seed, ...), stored verbatim.
    """

    coefficients: np.ndarray
    widths: np.ndarray
    canvas_size: tuple[int, int]
    duration: float
    fps: float
    basis: str = "bernstein"
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        coefficients = _float_array(self.coefficients, "SketchAnimation.coefficients")
        widths = _float_array(self.widths, "SketchAnimation.widths")
        bound = check_shape(coefficients, ("S", "P", "n+1", 2), "SketchAnimation.coefficients")
        check_shape(widths, ("F", "S"), "SketchAnimation.widths", bound)
        if bound["P"] % 3 != 1:
            raise ShapeError(
                "SketchAnimation.coefficients",
                ("S", "P", "n+1", 2),
                coefficients.shape,
                "P must be 3k + 1 (a chain of k cubic segments)",
            )
        if widths.shape[0] < 1:
            raise ShapeError("SketchAnimation.widths", ("F>=1", "S"), widths.shape)
        if not np.isfinite(coefficients).all() or not np.isfinite(widths).all():
            raise FormatError("SketchAnimation: coefficients and widths must be finite")
        if (widths < 0).any():
            raise FormatError("SketchAnimation.widths must be >= 0")
        size = tuple(int(s) for s in np.asarray(self.canvas_size).reshape(-1))
        if len(size) != 2 or min(size) <= 0:
            raise FormatError(
                f"SketchAnimation.canvas_size must be (W, H) > 0, got {self.canvas_size!r}"
            )
        for key in ("duration", "fps"):
            value = float(getattr(self, key))
            if not np.isfinite(value) or value <= 0:
                raise FormatError(f"SketchAnimation.{key} must be positive, got {value!r}")
            object.__setattr__(self, key, value)
        check_basis(self.basis)
        if self.basis in LOOPING_BASES and not np.array_equal(widths[0], widths[-1]):
            raise FormatError(
                "SketchAnimation: a looping animation's widths must end as they start "
                "(widths[-1] == widths[0]: t = 1 is t = 0)"
            )
        try:
            metadata = json.loads(json.dumps(dict(self.metadata)))
        except (TypeError, ValueError) as error:
            raise FormatError(
                f"SketchAnimation.metadata must be JSON-serialisable: {error}"
            ) from None
        coefficients.setflags(write=False)
        widths.setflags(write=False)
        object.__setattr__(self, "coefficients", coefficients)
        object.__setattr__(self, "widths", widths)
        object.__setattr__(self, "canvas_size", size)
        object.__setattr__(self, "metadata", metadata)

    @property
    def num_strokes(self) -> int:
        """S."""
        return int(self.coefficients.shape[0])

    @property
    def points_per_stroke(self) -> int:
        """P = 3k + 1 control points per stroke."""
        return int(self.coefficients.shape[1])

    @property
    def degree(self) -> int:
        """n, the trajectory degree."""
        return int(self.coefficients.shape[2]) - 1

    @property
    def loops(self) -> bool:
        """Whether the animation is a seamless loop (its basis is periodic)."""
        return self.basis in LOOPING_BASES

    def num_frames_at(self, fps: float) -> int:
        """Frames needed to play the animation at ``fps``: ``round(duration * fps)``, at least 1."""
        if not fps > 0:
            raise ValueError(f"fps must be positive, got {fps!r}")
        return max(1, round(self.duration * fps))

    def frame_times(self, fps: float | None = None) -> np.ndarray:
        """Normalised times (K,) of the K = ``num_frames_at(fps)`` output frames, from 0 to 1;
        for a loop, k / K (the frame after the last is t = 1, the first again).

        ``fps`` defaults to the source frame rate.
        """
        count = self.num_frames_at(self.fps if fps is None else fps)
        if self.loops:
            return np.arange(count) / count
        if count == 1:
            return np.zeros(1)
        return np.linspace(0.0, 1.0, count)

    def source_positions(self, t: np.ndarray) -> np.ndarray:
        """Where normalised times ``t`` fall among the source frames: source frame j (of
        ``num_frames_at(fps)``) at position j, fractional in between; a loop's t = 1 is
        position K, its frame 0 again."""
        count = self.num_frames_at(self.fps)
        return np.asarray(t, dtype=np.float64) * (count if self.loops else count - 1)

    def control_points(self, t: np.ndarray | float) -> np.ndarray:
        """Control points at normalised times ``t``.

        Args:
            t: (T,) or a scalar, in [0, 1].

        Returns:
            (T, S, P, 2) control points in pixels, in the coefficients' dtype.
        """
        import torch

        from dmt_core.motion.trajectory import evaluate

        times = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if times.ndim != 1:
            raise ShapeError("t", ("T",), times.shape)
        coefficients = torch.from_numpy(np.array(self.coefficients))
        points = evaluate(coefficients, torch.from_numpy(times), self.basis)  # (S, P, T, 2)
        return points.permute(2, 0, 1, 3).numpy()

    def widths_at(self, t: np.ndarray | float) -> np.ndarray:
        """Stroke widths (T, S) at normalised times ``t`` (T,), linearly interpolated."""
        times = np.clip(np.atleast_1d(np.asarray(t, dtype=np.float64)), 0.0, 1.0)
        samples = self.widths.shape[0]
        if samples == 1:
            return np.repeat(self.widths, times.shape[0], axis=0)
        grid = np.linspace(0.0, 1.0, samples)
        columns = [np.interp(times, grid, self.widths[:, s]) for s in range(self.num_strokes)]
        return np.stack(columns, axis=1).astype(self.widths.dtype)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SketchAnimation):
            return NotImplemented
        return (
            self.canvas_size == other.canvas_size
            and self.duration == other.duration
            and self.fps == other.fps
            and self.basis == other.basis
            and self.metadata == other.metadata
            and self.coefficients.dtype == other.coefficients.dtype
            and np.array_equal(self.coefficients, other.coefficients)
            and np.array_equal(self.widths, other.widths)
        )

    # Arrays inside: equal values, no hash (mypy expects a method here).
    __hash__ = None  # type: ignore[assignment]

    def save(self, path: str | os.PathLike[str], force: bool = True) -> Path:
        """Write the native ``.dmt`` file atomically (format in docs/formats.md)."""
        header = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "canvas_size": list(self.canvas_size),
            "duration": self.duration,
            "fps": self.fps,
            "basis": self.basis,
            "metadata": self.metadata,
        }
        with (
            atomic_path(path, force=force) as temp,
            zipfile.ZipFile(temp, "w", compression=zipfile.ZIP_DEFLATED) as archive,
        ):
            write_member(archive, "header.json", json.dumps(header, indent=2, sort_keys=True))
            for name, array in (("coefficients", self.coefficients), ("widths", self.widths)):
                buffer = io.BytesIO()
                np.save(buffer, array, allow_pickle=False)
                write_member(archive, f"{name}.npy", buffer.getvalue())
        return Path(path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SketchAnimation:
        """Read a native ``.dmt`` file. Never unpickles anything.

        Raises:
            InputError: the file is missing or not a zip archive.
            FormatError: members, version or contents are wrong, naming the file.
        """
        file = Path(path)
        where = f"animation file {str(file)!r}"
        try:
            with ArrayArchive(file, where, kind="a .dmt archive (not a zip file)") as archive:
                missing = {"header.json", "coefficients.npy", "widths.npy"} - archive.names
                if missing:
                    raise FormatError(
                        f"{where} lacks {', '.join(sorted(missing))}; is it a .dmt file?"
                    )
                header = json.loads(archive.read_text("header.json"))
                arrays = {name: archive.read(name) for name in ("coefficients", "widths")}
        except DmtError:
            raise  # the archive's own checks name the file
        except (ValueError, RecursionError) as error:  # JSON: malformed, or nested too deep
            raise FormatError(f"{where} is damaged: {error}") from None
        if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
            raise FormatError(f"{where} is not a dmt sketch animation (header format field)")
        version = header.get("format_version")
        if not isinstance(version, int) or version > FORMAT_VERSION:
            raise FormatError(
                f"{where} has format version {version!r}; this dmt reads up to "
                f"{FORMAT_VERSION}: upgrade dmt-sketch"
            )
        try:
            return cls(
                coefficients=arrays["coefficients"],
                widths=arrays["widths"],
                canvas_size=tuple(header["canvas_size"]),
                duration=header["duration"],
                fps=header["fps"],
                basis=header.get("basis", "bernstein"),
                metadata=header.get("metadata", {}),
            )
        except KeyError as error:
            raise FormatError(f"{where}: header lacks {error}") from None
        except (ShapeError, FormatError, TypeError, ValueError) as error:
            raise FormatError(f"{where}: {error}") from None


def _float_array(value: Any, what: str) -> np.ndarray:
    array = np.array(value, copy=True)
    if array.dtype not in (np.float32, np.float64):
        if np.issubdtype(array.dtype, np.number) and not np.issubdtype(
            array.dtype, np.complexfloating
        ):
            array = array.astype(np.float32)
        else:
            raise ShapeError(
                what, (), array.shape, f"dtype must be float32 or float64, got {array.dtype}"
            )
    return array
