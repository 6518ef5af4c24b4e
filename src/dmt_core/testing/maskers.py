"""The masker contract: one bool mask per frame that finds the moving square."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from dmt_core.data.video import Video
from dmt_core.testing import samples
from dmt_core.testing.base import PluginContract
from dmt_core.testing.inputs import SAMPLE_RANGE, CountingVideo, ProgressRecorder, VideoInput


def region_j(found: np.ndarray, truth: np.ndarray) -> float:
    """Region similarity J of two (H, W) bool masks: intersection over union (0 when both are
    empty)."""
    return float((found & truth).sum() / max(1, (found | truth).sum()))


class MaskerContract(VideoInput, PluginContract):
    """Checks for ``masker`` plugins: one (H, W) bool mask per frame, deterministic."""

    plugin_type = "masker"
    #: True when a frame's mask depends on that frame alone (False for maskers that reason over
    #: the clip, such as motion-based ones, whose masks of a range may differ).
    masks_are_per_frame: bool = True
    #: False for maskers that do not look for an object (the whole frame, say): the check that
    #: the masks find the sample square is then skipped.
    finds_objects: bool = True
    #: The least intersection over union of a frame's mask with the square's (16 x 16 px): a
    #: boundary a few pixels off passes, the background does not (a neighbouring frame's
    #: square would, which is what the motion tolerance is for).
    min_overlap: float = 0.5
    #: How far (px) a mask's centre may move from where the square took it, against the first
    #: frame's: the square moves 2 px a frame, so a mask one frame late is 2 px off.
    motion_tolerance: float = 1.5

    def test_one_bool_mask_per_frame(self, instance: Any, video: Video) -> None:
        """A (T, H, W) bool array: one mask per frame, the frames' size."""
        masks = instance.masks(video)
        width, height = video.size
        assert isinstance(masks, np.ndarray)
        assert masks.shape == (len(video), height, width), f"got {masks.shape}"
        assert masks.dtype == np.bool_, f"got dtype {masks.dtype}"

    def test_is_deterministic(self, instance: Any, video: Video) -> None:
        """The same input gives the same output."""
        np.testing.assert_array_equal(instance.masks(video), instance.masks(video))

    def test_masks_the_moving_square(self, instance: Any, video: Video) -> None:
        """Each frame's mask overlaps the sample square's by ``min_overlap`` (IoU) and its
        centre moves with the square (2 px right a frame) within ``motion_tolerance``."""
        if not self.finds_objects:
            pytest.skip("declared not to look for objects (finds_objects = False)")
        found, truth = instance.masks(video), samples.sample_masks(len(video), video.size)
        for t, (mask, square) in enumerate(zip(found, truth, strict=True)):
            overlap = region_j(mask, square)
            assert overlap >= self.min_overlap, (
                f"frame {t}: the mask overlaps the square by {overlap:.2f} (IoU; at least "
                f"{self.min_overlap}): is it the object, not the background?"
            )
        centres = np.array([np.argwhere(mask).mean(axis=0)[::-1] for mask in found])  # (x, y)
        moved = centres - centres[0]
        expected = np.arange(len(found))[:, None] * np.array([samples.STEP, 0.0])
        error = np.linalg.norm(moved - expected, axis=-1)
        assert error.max() <= self.motion_tolerance, (
            f"frame {int(error.argmax())}: the mask's centre moved by "
            f"{moved[int(error.argmax())].round(2)}, the square by {expected[int(error.argmax())]}"
            f" (tolerance {self.motion_tolerance} px): are the masks in frame order?"
        )

    def test_trusted_frames_lie_in_the_range(self, instance: Any, video: Video) -> None:
        """``trusted_frames`` are sorted video frame numbers of the range asked for (the
        default: none)."""
        first, stop = SAMPLE_RANGE.bounds(len(video))
        for frames, low, high in ((SAMPLE_RANGE, first, stop), (None, 0, len(video))):
            trusted = (
                instance.trusted_frames(video)
                if frames is None
                else (instance.trusted_frames(video, frames))
            )
            assert all(isinstance(f, int) for f in trusted), f"not ints: {trusted!r}"
            assert list(trusted) == sorted(set(trusted)), f"not sorted, or repeated: {trusted}"
            assert all(low <= f < high for f in trusted), (
                f"trusted frames {trusted} outside frames {low}:{high}"
            )

    def test_frame_range(self, instance: Any, video: Video) -> None:
        """``frames`` selects the range: its masks, equal to the whole clip's on those frames;
        only those frames are decoded."""
        counting = CountingVideo(video)
        first, stop = SAMPLE_RANGE.bounds(len(video))
        masks = instance.masks(counting, SAMPLE_RANGE)
        width, height = video.size
        assert masks.shape == (stop - first, height, width), f"got {masks.shape}"
        outside = sorted(set(counting.decoded) - set(range(first, stop)))
        assert not outside, f"decoded frames {outside} outside the range {SAMPLE_RANGE}"
        if self.masks_are_per_frame:
            np.testing.assert_array_equal(masks, instance.masks(video)[first:stop])

    def test_reports_progress(self, instance: Any, video: Video) -> None:
        """Progress is reported, never past its total, and the last update marks its stage
        done."""
        recorder = ProgressRecorder()
        instance.masks(video, progress=recorder)
        recorder.assert_well_formed()
