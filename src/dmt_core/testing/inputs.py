"""What the tracker and masker contracts feed plugins: the sample clip, a video that counts its
decodes, a progress recorder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dmt_core.data.frames import FrameRange
from dmt_core.data.video import Video
from dmt_core.progress import ProgressUpdate
from dmt_core.testing import samples


class ProgressRecorder:
    """A progress callback that keeps every update (checks that a plugin reports progress)."""

    def __init__(self) -> None:
        self.updates: list[ProgressUpdate] = []

    def __call__(self, update: ProgressUpdate) -> None:
        assert isinstance(update, ProgressUpdate)
        self.updates.append(update)

    def assert_well_formed(self) -> None:
        """Some progress was reported, no stage passed its total (a bar showing ``21/20``),
        and the last update marks its stage done."""
        assert self.updates, "no progress reported"
        over = [u for u in self.updates if u.total is not None and u.completed > u.total]
        assert not over, (
            f"stage {over[0].stage!r} reported {over[0].completed:g} of {over[0].total:g} units"
        )
        assert self.updates[-1].done, "the last update must mark its stage done"


class CountingVideo(Video):
    """A video that records which frames were decoded (``decoded``), to check that a plugin
    reads only the frames it was asked for."""

    def __init__(self, video: Video) -> None:
        self.inner = video
        self.path, self.fps, self.size = video.path, video.fps, video.size
        self.decoded: list[int] = []

    @property
    def num_frames(self) -> int:
        return self.inner.num_frames

    def frame(self, index: int) -> np.ndarray:
        self.decoded.append(index % self.num_frames)
        return self.inner.frame(index)


#: The frame range the range checks use on the 8-frame sample clip.
SAMPLE_RANGE = FrameRange(2, 6)


class VideoInput:
    """Mixin: the sample clip as a fixture (the tracker and masker contracts)."""

    def make_video(self, tmp_path: Path) -> Video:
        """The clip the checks run on (default: :func:`samples.write_sample_video`)."""
        return Video.open(
            samples.write_sample_video(tmp_path / "sample-frames"), fps=samples.SAMPLE_FPS
        )

    @pytest.fixture
    def video(self, tmp_path: Path) -> Video:
        return self.make_video(tmp_path)
