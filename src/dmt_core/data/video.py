"""Lazy, streaming access to the frames of a clip: a video file or a folder of images."""

from __future__ import annotations

import os
import re
import warnings
from abc import ABC, abstractmethod
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from dmt_core.errors import InputError

VIDEO_SUFFIXES = frozenset({".mp4", ".avi", ".mov", ".webm", ".mkv", ".m4v", ".gif"})
IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"})
DEFAULT_FOLDER_FPS = 24.0
#: Largest frame dmt decodes (pixels): 8K UHD is 33 Mpx; beyond 64 Mpx a frame alone needs
#: 192 MiB and the optimisation works at a few hundred pixels anyway.
MAX_FRAME_PIXELS = 64_000_000


def check_frame_size(width: int, height: int, where: str) -> None:
    """Refuse frames too large to decode safely, before decoding them."""
    if width * height > MAX_FRAME_PIXELS:
        raise InputError(
            f"{where} has {width} x {height} frames ({width * height / 1e6:.0f} Mpx); dmt reads "
            f"frames up to {MAX_FRAME_PIXELS / 1e6:.0f} Mpx: downscale the video first (for "
            "example ffmpeg -i IN -vf scale=1920:-2 OUT)"
        )


class Video(ABC):
    """A clip whose frames are decoded on demand, never all held in memory.

    Frames are ``uint8`` RGB arrays of shape (H, W, 3). Use :meth:`Video.open` to get one.

    Attributes:
        path: the file or folder the frames come from.
        fps: frames per second (> 0).
        size: (W, H) in pixels.
    """

    path: Path
    fps: float
    size: tuple[int, int]

    @staticmethod
    def open(path: str | os.PathLike[str], fps: float | None = None) -> Video:
        """Open a video file (mp4, avi, mov, webm, mkv, gif) or a folder of images.

        Args:
            path: the file or folder. Images in a folder are ordered by their names, with digit
                runs compared as numbers (``2.png`` before ``10.png``).
            fps: frame rate; overrides the container's for a file, and defaults to 24 for a
                folder (which has none of its own).

        Raises:
            InputError: the path is missing, is not a readable video, holds no frames, or is a
                folder without images.
        """
        location = Path(path)
        if fps is not None and not (np.isfinite(fps) and fps > 0):
            raise InputError(f"frame rate for {str(location)!r} must be positive, got {fps!r}")
        if location.is_dir():
            return ImageFolder(location, fps)
        if not location.exists():
            raise InputError(f"video {str(location)!r} does not exist")
        return VideoFile(location, fps)

    def __len__(self) -> int:
        return self.num_frames

    @property
    @abstractmethod
    def num_frames(self) -> int:
        """The number of frames."""

    @abstractmethod
    def frame(self, index: int) -> np.ndarray:
        """Decode frame ``index`` (0-based) as uint8 RGB (H, W, 3)."""

    def frames(
        self, start: int = 0, stop: int | None = None, step: int = 1
    ) -> Iterator[np.ndarray]:
        """Stream frames ``start, start + step, ... < stop`` one at a time."""
        for index in range(*slice(start, stop, step).indices(self.num_frames)):
            yield self.frame(index)

    def __iter__(self) -> Iterator[np.ndarray]:
        return self.frames()

    def _check_index(self, index: int) -> int:
        if not -self.num_frames <= index < self.num_frames:
            raise IndexError(
                f"frame {index} is outside {str(self.path)!r} ({self.num_frames} frames)"
            )
        return index % self.num_frames

    def __repr__(self) -> str:
        w, h = self.size
        where = str(self.path)
        kind = type(self).__name__
        return f"{kind}({where!r}, {self.num_frames} frames, {w}x{h}, {self.fps:g} fps)"


class VideoFile(Video):
    """A video file decoded with OpenCV; sequential reads never seek."""

    def __init__(self, path: Path, fps: float | None = None) -> None:
        import cv2

        self.path = path
        self._capture = cv2.VideoCapture(str(path))
        if not self._capture.isOpened():
            raise InputError(
                f"cannot read video {str(path)!r}: not a video OpenCV can decode "
                f"(supported: {', '.join(sorted(VIDEO_SUFFIXES))}, or a folder of images)"
            )
        width = int(self._capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(self._capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        check_frame_size(width, height, f"video {str(path)!r}")
        count = int(self._capture.get(cv2.CAP_PROP_FRAME_COUNT))
        self._next = 0
        first = self._read()
        if first is None:
            raise InputError(f"video {str(path)!r} holds no decodable frames")
        height, width = first.shape[:2] if width <= 0 or height <= 0 else (height, width)
        if count <= 0:
            # Some containers (webm, streamed mp4) carry no frame count: count by decoding.
            count = 1
            while self._capture.grab():
                count += 1
            self._seek(0)
        self._count = count
        self.size = (width, height)
        container_fps = float(self._capture.get(cv2.CAP_PROP_FPS))
        if fps is not None:
            self.fps = float(fps)
        elif np.isfinite(container_fps) and container_fps > 0:
            self.fps = container_fps
        else:
            raise InputError(f"video {str(path)!r} does not state its frame rate; pass --fps")
        self._cached: tuple[int, np.ndarray] | None = (0, first)

    @property
    def num_frames(self) -> int:
        return self._count

    def frame(self, index: int) -> np.ndarray:
        index = self._check_index(index)
        if self._cached is not None and self._cached[0] == index:
            return self._cached[1].copy()
        if index != self._next:
            self._seek(index)
        image = self._read()
        if image is None:
            raise InputError(
                f"video {str(self.path)!r} ends at frame {index} although it declares "
                f"{self._count} frames; the file may be truncated"
            )
        self._cached = (index, image)
        return image.copy()

    def _seek(self, index: int) -> None:
        import cv2

        self._capture.set(cv2.CAP_PROP_POS_FRAMES, index)
        self._next = index

    def _read(self) -> np.ndarray | None:
        import cv2

        ok, image = self._capture.read()
        if not ok or image is None:
            return None
        self._next += 1
        if image.ndim == 2:
            return cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)

    def close(self) -> None:
        """Release the decoder (also done when the object is garbage collected)."""
        self._capture.release()


class ImageFolder(Video):
    """A folder of equally sized images, one per frame, in natural name order."""

    def __init__(self, path: Path, fps: float | None = None) -> None:
        self.path = path
        self._files = list_images(path)
        if not self._files:
            raise InputError(
                f"folder {str(path)!r} holds no images "
                f"({', '.join(sorted(IMAGE_SUFFIXES))}); give a video file or a folder of frames"
            )
        first = self._decode(self._files[0])
        self.size = (int(first.shape[1]), int(first.shape[0]))
        self.fps = float(fps) if fps is not None else DEFAULT_FOLDER_FPS

    @property
    def num_frames(self) -> int:
        return len(self._files)

    @property
    def files(self) -> tuple[Path, ...]:
        """The image files, in frame order."""
        return tuple(self._files)

    def frame(self, index: int) -> np.ndarray:
        file = self._files[self._check_index(index)]
        image = self._decode(file)
        if (image.shape[1], image.shape[0]) != self.size:
            raise InputError(
                f"image {str(file)!r} is {image.shape[1]}x{image.shape[0]} but the first frame "
                f"of {str(self.path)!r} is {self.size[0]}x{self.size[1]}; all frames must match"
            )
        return image

    def _decode(self, file: Path) -> np.ndarray:
        import cv2

        # Every file is its own input: its header's size is checked before its pixels are
        # decoded (a pixel count, so EXIF rotation does not matter; frame() checks the shape).
        check_frame_size(*image_size(file), f"folder {str(self.path)!r}")
        image = cv2.imread(str(file), cv2.IMREAD_COLOR)
        if image is None:
            raise InputError(f"cannot decode image {str(file)!r}")
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def image_size(file: Path) -> tuple[int, int]:
    """(width, height) from the image's header (Pillow reads no pixels for this).

    Raises:
        InputError: not an image Pillow knows, or one past Pillow's decompression-bomb limit.
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(file) as image:
                return image.size
    except Image.DecompressionBombError as error:
        raise InputError(
            f"image {str(file)!r} is too large to decode safely ({error}); downscale it first"
        ) from None
    except (UnidentifiedImageError, OSError, ValueError):
        raise InputError(f"cannot decode image {str(file)!r}") from None


def list_images(folder: Path) -> list[Path]:
    """The image files directly inside ``folder``, in natural name order."""
    files = (p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    return sorted(files, key=natural_key)


def natural_key(path: Path) -> tuple[object, ...]:
    """Sort key comparing digit runs as numbers: ``frame2`` < ``frame10``."""
    parts = re.split(r"(\d+)", path.name.lower())
    return tuple(int(p) if p.isdigit() else p for p in parts)


def mask_file_names(video: Video, first: int, stop: int) -> list[str]:
    """The file name of each frame's mask: the frame's own stem for an image folder, else its
    number (``00042.png``), so that the folder reads back as keyframes or as masks."""
    if isinstance(video, ImageFolder):
        names = [f"{video.files[i].stem}.png" for i in range(first, stop)]
        if len(set(names)) == len(names):
            return names
    return [f"{i:05d}.png" for i in range(first, stop)]
