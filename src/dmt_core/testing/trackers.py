"""The tracker contract: tracks that cover the clip and follow the sample square's motion."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dmt_core.data.tracks import Tracks
from dmt_core.data.video import Video
from dmt_core.testing import samples
from dmt_core.testing.base import PluginContract
from dmt_core.testing.inputs import SAMPLE_RANGE, CountingVideo, ProgressRecorder, VideoInput


class TrackerContract(VideoInput, PluginContract):
    """Checks for ``tracker`` plugins: shapes, dtypes, validity, queries, determinism, and
    that the tracks follow the sample square's known motion.

    Declared, not guessed: set ``resize_option`` to the name of an option that resizes frames
    before tracking (a float factor) to have :meth:`test_resize_keeps_video_pixels` run.
    """

    plugin_type = "tracker"
    #: How far (px) a visible track may be from the sample square's true corner. The square
    #: moves 2 px a frame, by whole pixels, over a flat ground: a tracker that follows it lands
    #: within a pixel (dmt's Lucas-Kanade and DIS flow within 0.75 px).
    motion_tolerance: float = 1.0
    #: An option (a float factor) that resizes frames before tracking; None: no such option.
    resize_option: str | None = None
    #: How far (video px) tracks made at half size may be from the truth: a pixel at half size
    #: is two of the video's.
    resize_tolerance: float = 2.0

    def make_queries(self, video: Video, frame: int = 0) -> np.ndarray:
        """(4, 3) queries (t, x, y) on the corners of the sample square in ``frame``."""
        corners = samples.square_corners(frame + 1)[frame]
        return np.column_stack([np.full(len(corners), frame), corners]).astype(np.float32)

    def assert_follows_the_square(self, tracks: Tracks, queries: np.ndarray) -> None:
        """Query n's track is visible from its frame on and, wherever visible, within
        ``motion_tolerance`` of where the square took that corner (rows are the range's)."""
        first = tracks.first_frame
        truth = samples.square_corners(first + tracks.num_frames)[first:]
        start = int(queries[0, 0]) - first
        assert tracks.visible[start:].all(), (
            f"queries of frame {start + first} are lost in frames "
            f"{sorted({first + t for t in np.nonzero(~tracks.visible[start:].all(1))[0] + start})}"
            " while the square stays in view"
        )
        error = np.linalg.norm(tracks.positions - truth, axis=-1)
        error = np.where(tracks.visible, error, 0.0)
        worst = np.unravel_index(int(error.argmax()), error.shape)
        assert error.max() <= self.motion_tolerance, (
            f"corner {worst[1]} is {error.max():.2f} px from the square's corner in frame "
            f"{worst[0] + first} (tolerance {self.motion_tolerance} px): it does not follow the "
            "motion (the square moves right by 2 px a frame)"
        )

    def test_tracks_cover_the_clip(self, instance: Any, video: Video) -> None:
        """``Tracks`` of every frame, the video's size and fps, float32 positions, bool visibility,
        at least one visible point."""
        tracks = instance.track(video)
        assert isinstance(tracks, Tracks)
        assert tracks.num_frames == len(video), (
            f"{tracks.num_frames} frames for a {len(video)}-frame clip"
        )
        assert tracks.size == video.size
        assert tracks.fps == pytest.approx(video.fps)
        assert tracks.positions.dtype == np.float32 and tracks.visible.dtype == np.bool_
        assert tracks.num_points > 0 and tracks.visible.any(), "no visible point at all"

    def test_visible_points_are_finite_and_inside_the_frame(
        self, instance: Any, video: Video
    ) -> None:
        """Visible positions are finite and inside [-0.5, W - 0.5] x [-0.5, H - 0.5] (pixel centres
        at integers)."""
        tracks = instance.track(video)
        seen = tracks.positions[tracks.visible]
        width, height = video.size
        assert np.isfinite(seen).all()
        assert (seen[:, 0] >= -0.5).all() and (seen[:, 0] <= width - 0.5).all()
        assert (seen[:, 1] >= -0.5).all() and (seen[:, 1] <= height - 0.5).all()

    def test_follows_the_given_queries(self, instance: Any, video: Video) -> None:
        """With queries: one track per query, in order, visible on its own frame and within 0.5 px
        of it there."""
        queries = self.make_queries(video)
        tracks = instance.track(video, queries=queries)
        assert tracks.num_points == len(queries), "one track per query, in order"
        for n, (t, x, y) in enumerate(queries):
            frame = int(t)
            assert tracks.visible[frame, n], f"query {n} is not visible on its own frame"
            found = tracks.positions[frame, n]
            assert np.abs(found - (x, y)).max() <= 0.5, (
                f"query {n} at ({x:g}, {y:g}) (x, y) in frame {frame} is tracked at "
                f"({found[0]:g}, {found[1]:g}) there (tolerance 0.5 px): are x and y swapped?"
            )

    def test_follows_the_sample_motion(self, instance: Any, video: Video) -> None:
        """Queries on the square's corners in frame 0 are followed through every frame."""
        queries = self.make_queries(video)
        self.assert_follows_the_square(instance.track(video, queries=queries), queries)

    def test_follows_queries_from_a_later_frame(self, instance: Any, video: Video) -> None:
        """Queries in frame 4 start there (rows keep video time: row t is frame t) and are
        followed onwards; a tracker that also tracks backwards must be right there too."""
        queries = self.make_queries(video, 4)
        self.assert_follows_the_square(instance.track(video, queries=queries), queries)

    def test_own_points_move_with_the_square(self, instance: Any, video: Video) -> None:
        """Without queries but with the square's masks, the points the tracker chooses on the
        square move with it, (2 px, 0) a frame: in every frame, their median displacement and
        80% of them within ``motion_tolerance`` (a tracker's own points may include a few weak
        ones on the square's border, where the flat ground lets them slide)."""
        masks = samples.sample_masks(len(video), video.size)
        tracks = instance.track(video, masks=masks)
        pixels = np.round(np.nan_to_num(tracks.positions[0])).astype(int)
        width, height = video.size
        inside = tracks.visible[0] & (pixels[:, 0] >= 0) & (pixels[:, 0] < width)
        inside &= (pixels[:, 1] >= 0) & (pixels[:, 1] < height)
        inside[inside] = masks[0][pixels[inside, 1], pixels[inside, 0]]
        assert inside.any(), "none of its own points starts on the square (given its masks)"
        step = np.array([samples.STEP, 0.0], np.float32)
        for t in range(1, tracks.num_frames):
            seen = inside & tracks.visible[t]
            moved = tracks.positions[t, seen] - tracks.positions[0, seen]
            if not len(moved):
                continue
            median = np.median(moved, axis=0)
            close = np.linalg.norm(moved - t * step, axis=-1) <= self.motion_tolerance
            assert np.linalg.norm(median - t * step) <= self.motion_tolerance, (
                f"frame {t}: its points on the square moved by {median} (median), expected "
                f"{t * step} (tolerance {self.motion_tolerance} px)"
            )
            assert close.mean() >= 0.8, (
                f"frame {t}: only {close.mean():.0%} of its points on the square moved by "
                f"{t * step} within {self.motion_tolerance} px (80% must)"
            )

    def test_accepts_masks(self, instance: Any, video: Video) -> None:
        """Masks of the clip's frames are accepted."""
        masks = samples.sample_masks(len(video), video.size)
        tracks = instance.track(video, masks=masks)
        assert tracks.num_frames == len(video)

    def test_is_deterministic(self, instance: Any, video: Video) -> None:
        """The same input gives the same output."""
        assert instance.track(video) == instance.track(video)

    def test_reports_progress(self, instance: Any, video: Video) -> None:
        """Progress is reported, never past its total, and the last update marks its stage
        done."""
        recorder = ProgressRecorder()
        instance.track(video, progress=recorder)
        recorder.assert_well_formed()

    def test_frame_range(self, instance: Any, video: Video) -> None:
        """``frames`` selects the range: tracks of its frames only (row 0 is its first frame,
        ``first_frame`` says which), with queries given in video frame numbers, following the
        square; only those frames are decoded."""
        counting = CountingVideo(video)
        first, stop = SAMPLE_RANGE.bounds(len(video))
        queries = self.make_queries(video, first)
        tracks = instance.track(counting, SAMPLE_RANGE, queries=queries)
        assert tracks.num_frames == stop - first, f"{tracks.num_frames} frames for {stop - first}"
        assert tracks.first_frame == first, f"first_frame {tracks.first_frame}, expected {first}"
        assert tracks.size == video.size and not tracks.in_canvas
        self.assert_follows_the_square(tracks, queries)
        outside = sorted(set(counting.decoded) - set(range(first, stop)))
        assert not outside, f"decoded frames {outside} outside the range {SAMPLE_RANGE}"

    def test_frame_range_masks(self, instance: Any, video: Video) -> None:
        """Masks given with a range hold the range's frames only."""
        first, stop = SAMPLE_RANGE.bounds(len(video))
        masks = samples.sample_masks(len(video), video.size)[first:stop]
        tracks = instance.track(video, SAMPLE_RANGE, masks=masks)
        assert tracks.num_frames == stop - first

    def test_resize_keeps_video_pixels(self, tmp_path: Path, video: Video) -> None:
        """With ``resize_option`` at 0.5, frames are tracked at half size and the tracks stay
        in the video's own pixels (within ``resize_tolerance``)."""
        import dataclasses

        if self.resize_option is None:
            pytest.skip("no resize option declared (set resize_option = 'NAME' to check one)")
        fields = {f.name for f in dataclasses.fields(self.plugin.Options)}
        assert self.resize_option in fields, (
            f"resize_option {self.resize_option!r} is not an option of {self.plugin.__name__}"
        )
        options = dataclasses.replace(self.make_options(tmp_path), **{self.resize_option: 0.5})
        queries = self.make_queries(video, 1)
        tracks = self.plugin(options).track(video, queries=queries)
        assert tracks.num_frames == len(video) and tracks.size == video.size
        error = np.linalg.norm(tracks.positions[1:] - samples.square_corners()[1:], axis=-1)
        worst = float(np.where(tracks.visible[1:], error, 0).max())
        assert worst <= self.resize_tolerance, (
            f"at half size the tracks are up to {worst:.2f} px from the square's corners "
            f"(tolerance {self.resize_tolerance} px): are they in the video's pixels?"
        )
