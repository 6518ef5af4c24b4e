"""The ``sam`` masker: a promptable segmenter's masks (SAM 2 exported to ONNX), prompted by
dmt's own tracks of points inside the keyframe masks.

``-O masker.encoder=sam2_encoder.onnx -O masker.decoder=sam2_decoder.onnx`` with the
keyframes as the ``propagate`` masker takes them (``--mask FILE`` for the first frame, or
``--masks DIR`` with masks of some frames named by frame number); the files' contract is in
:mod:`dmt_plugins.maskers.segmenter`, the prompting in :mod:`dmt_plugins.maskers.prompting`,
the export recipe in docs/pipeline.md. ``--box``/``--point`` with the same two options segment
the box's frame with them too (the ``select`` masker).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.video import Video
from dmt_core.errors import InputError
from dmt_core.plugin.interfaces import BaseMasker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback
from dmt_plugins.maskers.keyframes import check_keyframe_source, keyframe_frames, read_keyframes
from dmt_plugins.maskers.prompting import Follower, FollowSettings
from dmt_plugins.maskers.segmenter import OnnxSegmenter

DEFAULTS = FollowSettings()


@dataclass(frozen=True)
class SamOptions:
    encoder: Path | None = option(None, "the segmenter's image encoder ONNX file")
    decoder: Path | None = option(None, "the segmenter's prompt/mask decoder ONNX file")
    first: Path | None = option(None, "mask of the first frame used (--mask FILE sets it)")
    folder: Path | None = option(
        None, "folder of keyframe masks named by frame number, e.g. 00000.png (--masks DIR)"
    )
    points: int = option(
        DEFAULTS.points, "points spread inside a mask for each prompt", minimum=1, maximum=64
    )
    min_score: float = option(
        DEFAULTS.min_score, "score under which the last good prompt is used", minimum=0, maximum=1
    )
    threshold: int = option(
        127, "grey level above which a keyframe pixel is on the object", minimum=0, maximum=254
    )
    threads: int = option(0, "onnxruntime threads (0: its default)", minimum=0)


def segmenter_of(
    encoder: Path | None, decoder: Path | None, threads: int, masker: str
) -> OnnxSegmenter:
    """The two files opened and checked.

    Raises:
        InputError: a file not given or missing. PluginError: a file that breaks the contract.
    """
    if encoder is None or decoder is None:
        raise InputError(
            f"masker {masker!r} needs both segmenter files: -O masker.encoder=ENCODER.onnx "
            "-O masker.decoder=DECODER.onnx (SAM 2 exported as docs/pipeline.md says)"
        )
    return OnnxSegmenter(Path(encoder), Path(decoder), threads)


class SamMasker(BaseMasker):
    """Keyframe masks followed by a promptable segmenter (see the module)."""

    name: ClassVar[str] = "sam"
    summary: ClassVar[str] = "a promptable segmenter's masks (SAM 2 in ONNX), prompted by tracks"
    Options: ClassVar[type] = SamOptions

    def segmenter(self) -> OnnxSegmenter:
        """The opened, checked files (opened once per instance)."""
        if "_segmenter" not in self.__dict__:
            o = self.options
            self.__dict__["_segmenter"] = segmenter_of(o.encoder, o.decoder, o.threads, self.name)
        return self.__dict__["_segmenter"]

    def validate(self) -> None:
        o = self.options
        check_keyframe_source(o.first, o.folder, self.name, "; or a box: --box X0,Y0,X1,Y1")
        self.segmenter()

    def trusted_frames(self, video: Video, frames: FrameRange = WHOLE) -> tuple[int, ...]:
        first, stop = frames.bounds(len(video), repr(str(video.path)))
        return keyframe_frames(self.options.first, self.options.folder, first, stop)

    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        self.validate()  # bad files are refused before any frame is decoded
        o = self.options
        first, stop = frames.bounds(len(video), repr(str(video.path)))
        keys = read_keyframes(video, o.first, o.folder, o.threshold, first, stop)
        follower = Follower(self.segmenter(), FollowSettings(o.points, o.min_score))
        return follower.masks(video, keys, first, stop, progress)
