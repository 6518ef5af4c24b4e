"""What the studio serves: the folders it may read, the clips opened from them, their masks.

Files are read only under the folders ``dmt studio`` was given (:meth:`Workspace.allowed`
resolves every path, symbolic links included, before it compares), and written only under its
work folder: uploads, each clip's masks, each run. A clip's masks come from the library's own
plugins: the ``select`` masker for a box and clicks on a frame, keyframe masks propagated by
the masker ``dmt run --masks DIR`` chooses, and the masks' checks
(:mod:`dmt_core.pipeline.canvas.mask_checks`).
"""

from __future__ import annotations

import hashlib
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dmt_core.data.video import IMAGE_SUFFIXES, VIDEO_SUFFIXES, Video
from dmt_core.errors import InputError
from dmt_core.progress import ProgressUpdate

#: Folders of images that hold masks, not frames (not listed as clips).
MASK_FOLDERS = ("mask", "masks")
#: Largest upload, MiB, unless ``dmt studio --max-upload-mb`` says otherwise.
MAX_UPLOAD_MIB = 200


class NotFound(InputError):
    """What a request names (a clip, a run, a file) is not there: the studio answers 404."""


class MaskingCancelled(InputError):
    """The user cancelled the masks being made (nothing of them was kept)."""


@dataclass
class Clip:
    """A clip the studio opened.

    Attributes:
        id: its handle in the API (a digest of its resolved path).
        path: the video file or frame folder.
        video: the opened video.
        folder: the clip's own folder under the work folder (keyframes, masks).
        keyframes: frame -> (H, W) bool mask the user gave or corrected there.
    """

    id: str
    path: Path
    video: Video
    folder: Path
    keyframes: dict[int, np.ndarray] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)
    #: How far the masks being made have got: stage, completed, total (the page polls it).
    masking: dict[str, Any] = field(default_factory=dict)
    #: A promptable segmenter's encoder and decoder files, or None (the classical maskers).
    segmenter: tuple[Path, Path] | None = None
    #: Set to stop the masks being made at the masker's next progress update.
    cancel_masking: threading.Event = field(default_factory=threading.Event)

    def note_masking(self, update: ProgressUpdate) -> None:
        """A masker's progress, as :attr:`masking` shows it; where a cancel was asked, raises
        :class:`MaskingCancelled` instead (the masker stops there)."""
        if self.cancel_masking.is_set():
            raise MaskingCancelled(
                "making the masks was cancelled; the clip's masks are as they were"
            )
        self.masking = {
            "stage": update.stage,
            "completed": update.completed,
            "total": update.total,
            "done": update.done,
        }

    @property
    def name(self) -> str:
        """What the page calls it: a frame folder by its clip's folder too (``bear/frames``)."""
        return f"{self.path.parent.name}/{self.path.name}" if self.path.is_dir() else self.path.name

    @property
    def masks_folder(self) -> Path:
        return self.folder / "masks"

    @property
    def has_masks(self) -> bool:
        return self.masks_folder.is_dir() and any(self.masks_folder.iterdir())

    def describe(self) -> dict[str, Any]:
        width, height = self.video.size
        return {
            "id": self.id,
            "name": self.name,
            "frames": len(self.video),
            "fps": self.video.fps,
            "width": width,
            "height": height,
            "masks": self.has_masks,
            "keyframes": sorted(self.keyframes),
        }


class Workspace:
    """The studio's folders and clips (see the module)."""

    def __init__(
        self,
        roots: list[Path],
        work: Path,
        max_upload_mib: float = MAX_UPLOAD_MIB,
        segmenter: tuple[Path, Path] | None = None,
    ) -> None:
        """``segmenter``: a promptable segmenter's encoder and decoder files (the ``sam``
        masker's), which then pick the object and follow it; checked here, so a bad file is
        refused before the studio serves anything."""
        if not roots:
            raise InputError("dmt studio needs at least one folder to serve clips from")
        for root in roots:
            if not root.is_dir():
                raise InputError(f"dmt studio: {str(root)!r} is not a folder")
        self.roots = [root.resolve() for root in roots]
        self.work = work.resolve()
        self.uploads = self.work / "uploads"
        self.max_upload_bytes = int(max_upload_mib * 1024 * 1024)
        self.clips: dict[str, Clip] = {}
        self._lock = threading.Lock()
        self.segmenter = segmenter
        if segmenter is not None:
            from dmt_plugins.maskers.segmenter import OnnxSegmenter

            OnnxSegmenter(*segmenter)

    def allowed(self, text: str) -> Path:
        """``text`` as a path the studio may read: under one of its folders (or an upload).

        Raises:
            InputError: anything else, or a path that does not exist.
        """
        path = Path(text).expanduser()
        if not path.is_absolute():
            path = self.roots[0] / path
        resolved = path.resolve()
        if not any(resolved.is_relative_to(root) for root in [*self.roots, self.uploads]):
            raise InputError(f"{text!r} is outside the folders this studio serves")
        if not resolved.exists():
            raise InputError(f"{text!r} does not exist")
        return resolved

    def listing(self) -> list[dict[str, str]]:
        """The clips under the folders: video files and folders of frames, at most two
        folders deep."""
        found = []
        for root in self.roots:
            for path in sorted(root.rglob("*")):
                inside = path.relative_to(root).parts  # a hidden folder above the root is fine
                if len(inside) > 3 or any(part.startswith(".") for part in inside):
                    continue
                if (path.is_file() and path.suffix.lower() in VIDEO_SUFFIXES) or (
                    path.is_dir() and path.name not in MASK_FOLDERS and _frame_folder(path)
                ):
                    found.append({"path": str(path.relative_to(root)), "root": str(root)})
        return found

    def open(self, text: str) -> Clip:
        """The clip at ``text`` (checked by :meth:`allowed`), opened once."""
        path = self.allowed(text)
        key = hashlib.sha1(str(path).encode()).hexdigest()[:12]
        with self._lock:
            if key not in self.clips:
                video = Video.open(path)
                folder = self.work / "clips" / key
                folder.mkdir(parents=True, exist_ok=True)
                self.clips[key] = Clip(key, path, video, folder, segmenter=self.segmenter)
            return self.clips[key]

    def clip(self, key: str) -> Clip:
        try:
            return self.clips[key]
        except KeyError:
            raise NotFound(f"no clip {key!r} is open; open it first") from None


def _frame_folder(path: Path) -> bool:
    """Whether ``path`` holds frames (images) directly."""
    try:
        return any(p.suffix.lower() in IMAGE_SUFFIXES for p in path.iterdir())
    except OSError:
        return False
