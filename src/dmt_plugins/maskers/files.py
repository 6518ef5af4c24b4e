"""The ``files`` masker: object masks a user made elsewhere (a segmentation tool, DAVIS)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.video import Video, list_images
from dmt_core.errors import InputError
from dmt_core.plugin.interfaces import BaseMasker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback, ProgressStage
from dmt_plugins.maskers.common import object_mask, read_mask_values


@dataclass(frozen=True)
class FileMaskerOptions:
    folder: Path | None = option(
        None, "folder of mask images, one per frame in name order (--masks DIR sets it)"
    )
    threshold: int = option(
        127, "grey level above which a mask pixel is on the object", minimum=0, maximum=254
    )
    label: int | None = option(
        None,
        "the object to read from masks whose pixel values label objects (1, 2, ...: DAVIS "
        "2017, most annotation tools); none: every object",
        minimum=1,
        maximum=255,
    )


class FileMasker(BaseMasker):
    """Reads one mask image per frame (any format OpenCV reads; colour is turned grey), black
    and white or labelling each object by its own value (a palette PNG's indices, or small grey
    levels: :func:`~dmt_plugins.maskers.common.read_mask_values`); ``label`` picks one object.

    There must be exactly as many images as frames, each the size of the frames.
    """

    name: ClassVar[str] = "files"
    summary: ClassVar[str] = "object masks read from a folder of images, one per frame"
    Options: ClassVar[type] = FileMaskerOptions

    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        folder = self.options.folder
        if folder is None:
            raise InputError(
                "masker 'files' needs a folder: pass --masks DIR or -O masker.folder=DIR"
            )
        if not Path(folder).is_dir():
            raise InputError(f"mask folder {str(folder)!r} does not exist")
        files = list_images(Path(folder))
        if len(files) != len(video):
            raise InputError(
                f"mask folder {str(folder)!r} holds {len(files)} images but the clip has "
                f"{len(video)} frames; give one mask per frame"
            )
        first, stop = frames.bounds(len(video), repr(str(video.path)))
        width, height = video.size
        result = np.zeros((stop - first, height, width), dtype=bool)
        with ProgressStage(progress, "masking", total=stop - first) as stage:
            for index, file in enumerate(files[first:stop]):
                values, labelled = read_mask_values(file, video.size)
                options = self.options
                result[index] = object_mask(values, labelled, options.threshold, options.label)
                stage.advance()
        return result
