"""The six plugin contracts: behaviour checks per plugin type.

A plugin author writes, in their own test suite::

    from dmt_core.testing import ExporterContract

    class TestCsvExporter(ExporterContract):
        plugin = CsvExporter

and gets every check below plus the shared ones of :class:`~dmt_core.testing.base.PluginContract`.
Override the ``make_*`` methods to feed the checks other inputs.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dmt_core import samples
from dmt_core.animation import SketchAnimation
from dmt_core.frames import FrameRange
from dmt_core.interfaces import Encoding, LossContext
from dmt_core.progress import ProgressUpdate
from dmt_core.testing.base import PluginContract
from dmt_core.testing.readers import ReadBack, read_known
from dmt_core.tracks import Tracks
from dmt_core.video import Video


class _Recorder:
    def __init__(self) -> None:
        self.updates: list[ProgressUpdate] = []

    def __call__(self, update: ProgressUpdate) -> None:
        assert isinstance(update, ProgressUpdate)
        self.updates.append(update)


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


class _VideoInput:
    """Mixin: the sample clip as a fixture."""

    def make_video(self, tmp_path: Path) -> Video:
        """The clip the checks run on (default: :func:`samples.write_sample_video`)."""
        return Video.open(
            samples.write_sample_video(tmp_path / "sample-frames"), fps=samples.SAMPLE_FPS
        )

    @pytest.fixture
    def video(self, tmp_path: Path) -> Video:
        return self.make_video(tmp_path)


class TrackerContract(_VideoInput, PluginContract):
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
            np.testing.assert_allclose(tracks.positions[frame, n], (x, y), atol=0.5)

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
        """Progress is reported, and the last update marks its stage done."""
        recorder = _Recorder()
        instance.track(video, progress=recorder)
        assert recorder.updates, "no progress reported"
        assert recorder.updates[-1].done, "the last update must mark its stage done"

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


class MaskerContract(_VideoInput, PluginContract):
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
            overlap = (mask & square).sum() / max(1, (mask | square).sum())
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
        """Progress is reported, and the last update marks its stage done."""
        recorder = _Recorder()
        instance.masks(video, progress=recorder)
        assert recorder.updates and recorder.updates[-1].done


class ExporterContract(PluginContract):
    """Checks for ``exporter`` plugins: output written, atomic, deterministic, and read back:
    its frames, canvas and duration at two frame rates, and where it draws the first frame.

    Reading back uses :meth:`read_back`; by default the kit's reader for the formats it knows
    (:mod:`dmt_core.testing.readers`). For another format, override it: the checks that need
    it fail until it exists.
    """

    plugin_type = "exporter"
    export_fps: float = 12.0
    #: How far (px) control points read back may be from the animation's: writers round to
    #: 0.01 px and fit keyframes within 0.25 px; a half-pixel convention slip is 0.5 px.
    point_tolerance: float = 0.3
    #: How far (px) a raster first frame's ink centre may be from the strokes' (their curves
    #: sampled by arc length): round caps and antialiasing move it by a fraction of a pixel; a
    #: flipped or transposed picture moves it by many.
    ink_tolerance: float = 1.0

    def make_animation(self) -> SketchAnimation:
        return samples.sample_animation()

    def read_back(self, path: Path) -> ReadBack | None:
        """Parse the output at ``path`` (default: :func:`~dmt_core.testing.readers.read_known`;
        ``None`` for a format the kit does not know)."""
        return read_known(path)

    def expected_canvas_size(self, animation: SketchAnimation) -> tuple[int, int]:
        """(W, H) the output should declare: the animation's canvas; an exporter that draws in
        another frame (``overlay``: the video's) overrides this."""
        return animation.canvas_size

    def _export(self, instance: Any, folder: Path, name: str = "out", fps: float = 0) -> Path:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}{instance.suffix}"
        instance.export(self.make_animation(), path, fps or self.export_fps)
        return path

    def _read(self, path: Path) -> ReadBack:
        parsed = self.read_back(path)
        assert parsed is not None, (
            f"the contract cannot read this exporter's output ({path.suffix or 'a folder'}): "
            "override read_back() to return a ReadBack of it"
        )
        return parsed

    def test_declares_a_suffix(self) -> None:
        """``suffix`` is ``''`` (the output is a folder) or starts with a dot."""
        suffix = self.plugin.suffix
        assert isinstance(suffix, str) and (suffix == "" or suffix.startswith(".")), (
            f"suffix must be '' (a folder) or start with '.', got {suffix!r}"
        )

    def test_writes_the_output(self, instance: Any, tmp_path: Path) -> None:
        """Exporting writes a non-empty file (or folder) at the path given."""
        path = self._export(instance, tmp_path / "a")
        assert path.exists(), f"nothing written at {path}"
        if path.is_file():
            assert path.stat().st_size > 0, "empty output file"
        else:
            assert any(path.iterdir()), "empty output folder"

    def test_leaves_no_temporary_files(self, instance: Any, tmp_path: Path) -> None:
        """Nothing but the output is left in its folder."""
        path = self._export(instance, tmp_path / "a")
        assert sorted(p.name for p in path.parent.iterdir()) == [path.name]

    def test_replaces_an_existing_output(self, instance: Any, tmp_path: Path) -> None:
        """Exporting again replaces the output with the same bytes and leaves nothing else."""
        first = self._export(instance, tmp_path / "a")
        before = _snapshot(first)
        second = self._export(instance, tmp_path / "a")
        assert second == first and _snapshot(second) == before
        assert sorted(p.name for p in first.parent.iterdir()) == [first.name]

    def test_refuses_to_overwrite_without_force(self, instance: Any, tmp_path: Path) -> None:
        """Through the core's export (as the CLI calls it), an existing output is kept."""
        from dmt_core.errors import OutputExistsError
        from dmt_core.export import export_animation

        path = self._export(instance, tmp_path / "a")
        before = _snapshot(path)
        with pytest.raises(OutputExistsError):
            export_animation(self.make_animation(), [instance], [path], fps=self.export_fps)
        assert _snapshot(path) == before
        export_animation(self.make_animation(), [instance], [path], fps=self.export_fps, force=True)
        assert path.exists()

    def test_is_deterministic(self, instance: Any, tmp_path: Path) -> None:
        """The same animation, exported twice, gives the same bytes."""
        first = self._export(instance, tmp_path / "a")
        second = self._export(instance, tmp_path / "b")
        assert _snapshot(first) == _snapshot(second), "same input gave different bytes"

    def test_frame_count_and_canvas(self, instance: Any, tmp_path: Path) -> None:
        """The output declares ``num_frames_at(fps)`` frames (where it has frames), the
        expected canvas, and lasts the animation's duration within a frame (where it says)."""
        animation = self.make_animation()
        parsed = self._read(self._export(instance, tmp_path / "a"))
        expected = animation.num_frames_at(self.export_fps)
        if parsed.frames is not None:
            assert parsed.frames == expected, f"{parsed.frames} frames; duration x fps = {expected}"
        if parsed.canvas_size is not None:
            expected_size = self.expected_canvas_size(animation)
            assert tuple(parsed.canvas_size) == expected_size, (
                f"output declares {tuple(parsed.canvas_size)}, expected {expected_size}"
            )
        if parsed.duration is not None:
            assert abs(parsed.duration - animation.duration) <= 1 / self.export_fps + 1e-6, (
                f"output lasts {parsed.duration:.3f} s, the animation {animation.duration:.3f} s"
            )

    def test_follows_the_frame_rate(self, instance: Any, tmp_path: Path) -> None:
        """Exported at ``export_fps`` and at twice it, the output has each rate's frames."""
        animation = self.make_animation()
        counts = {}
        for fps in (self.export_fps, 2 * self.export_fps):
            parsed = self._read(self._export(instance, tmp_path / f"fps{fps:g}", fps=fps))
            counts[fps] = (parsed.frames, animation.num_frames_at(fps))
        if all(found is None for found, _ in counts.values()):
            pytest.skip("the output has no frames (a format continuous in time)")
        for fps, (found, expected) in counts.items():
            assert found == expected, (
                f"exported at {fps:g} fps: {found} frames, expected {expected} (duration x fps)"
            )

    def test_draws_where_the_strokes_are(self, instance: Any, tmp_path: Path) -> None:
        """The first frame read back lies where the animation's strokes are at t = 0: its
        control points within ``point_tolerance`` (vector formats, in dmt's pixels), or its
        ink centred on the strokes within ``ink_tolerance`` (raster formats)."""
        animation = self.make_animation()
        if self.expected_canvas_size(animation) != animation.canvas_size:
            pytest.skip("the output is not drawn on the animation's canvas")
        parsed = self._read(self._export(instance, tmp_path / "a"))
        truth = animation.control_points(0.0)[0]
        if parsed.points is not None:
            points = np.asarray(parsed.points, np.float64)
            assert points.shape == truth.shape, (
                f"read {points.shape} control points, the animation has {truth.shape}"
            )
            off = float(np.abs(points - truth).max())
            assert off <= self.point_tolerance, (
                f"control points read back are up to {off:.2f} px from the animation's "
                f"(tolerance {self.point_tolerance} px; y down, pixel centres at integers)"
            )
        elif parsed.first_image is not None:
            ink = np.asarray(parsed.first_image, np.float64)
            assert ink.sum() > 0, "the first frame is blank"
            rows, columns = np.indices(ink.shape)
            centre = np.array([(ink * columns).sum(), (ink * rows).sum()]) / ink.sum()
            expected = _curve_centre(truth)
            off = float(np.linalg.norm(centre - expected))
            assert off <= self.ink_tolerance, (
                f"the first frame's ink is centred at {centre.round(2)}, the strokes at "
                f"{expected.round(2)} (x, y; tolerance {self.ink_tolerance} px)"
            )
        else:
            pytest.skip("the read-back has neither points nor a first image to compare")


def _curve_centre(points: np.ndarray) -> np.ndarray:
    """(2,) arc-length centre of (S, 3k + 1, 2) cubic strokes: where uniform ink would centre."""
    from dmt_core.evaluation.metrics import stroke_samples

    along = stroke_samples(points[None], per_segment=200)[0]  # (S, K, 2)
    middles = (along[:, 1:] + along[:, :-1]) / 2
    lengths = np.linalg.norm(np.diff(along, axis=1), axis=-1)[..., None]
    return (middles * lengths).sum(axis=(0, 1)) / lengths.sum()


def _snapshot(path: Path) -> dict[str, bytes]:
    if path.is_file():
        return {path.name: path.read_bytes()}
    return {
        str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()
    }


class EncoderContract(PluginContract):
    """Checks for ``encoder`` plugins: Encoding shapes, gradients, batch invariance."""

    plugin_type = "encoder"
    batch_tolerance: float = 1e-4
    #: How far ``encode_targets`` may be from ``encode`` (largest absolute difference of the
    #: embedding and of each layer); an ONNX-runtime path differs by float rounding.
    target_tolerance: float = 1e-4
    #: The least difference of cosine similarities the similarity check needs between two
    #: pictures ranked apart: a hundred times float32 rounding of a cosine (1e-7), far below
    #: what an encoder shows (kornia's: 2e-3; a 1-layer random test CLIP: 1.3e-4).
    similarity_margin: float = 1e-5

    def make_images(self, instance: Any) -> Any:
        import torch

        height, width = instance.input_size or (224, 224)
        generator = torch.Generator().manual_seed(0)
        return torch.rand(2, 3, height, width, generator=generator)

    def test_declares_its_input_size(self, instance: Any) -> None:
        """``input_size`` is None (any size) or (H, W) positive ints."""
        size = instance.input_size
        assert size is None or (
            len(size) == 2 and all(isinstance(v, int) and v > 0 for v in size)
        ), f"input_size must be None or (H, W) positive ints, got {size!r}"

    def test_encode_targets_equals_encode(self, instance: Any) -> None:
        """``encode_targets`` (the frames' path, without gradients) gives ``encode``'s result
        within ``target_tolerance``."""
        import torch

        images = self.make_images(instance)
        with torch.no_grad():
            direct, targets = instance.encode(images), instance.encode_targets(images)
        assert len(targets.layers) == len(direct.layers), "a different number of layers"
        pairs = [("embedding", direct.embedding, targets.embedding)]
        pairs += [(f"layer {i}", a, b) for i, (a, b) in
                  enumerate(zip(direct.layers, targets.layers, strict=True))]  # fmt: skip
        for what, a, b in pairs:
            assert a.shape == b.shape, f"{what}: encode {tuple(a.shape)}, targets {tuple(b.shape)}"
            gap = float((a - b).abs().max())
            assert gap <= self.target_tolerance, (
                f"{what}: encode_targets differs from encode by {gap:.3g} "
                f"(tolerance {self.target_tolerance})"
            )

    def test_saliency_map(self, instance: Any) -> None:
        """``saliency`` gives an (H, W) map in [0, 1] that is higher on the sample square than
        on the empty paper around it."""
        frame = samples.sample_frames(1)[0]
        saliency = np.asarray(instance.saliency(frame))
        assert saliency.shape == frame.shape[:2], f"got {saliency.shape}"
        assert np.isfinite(saliency).all() and saliency.min() >= 0 and saliency.max() <= 1
        square = samples.sample_masks(1)[0]
        assert saliency[square].mean() > saliency[~square].mean()

    def test_encoding_shapes(self, instance: Any) -> None:
        """An ``Encoding``: a finite (B, D) embedding and (B, C, h, w) layers, B the images'."""
        import torch

        images = self.make_images(instance)
        encoding = instance.encode(images)
        assert isinstance(encoding, Encoding)
        assert encoding.embedding.ndim == 2 and encoding.embedding.shape[0] == images.shape[0]
        assert torch.isfinite(encoding.embedding).all()
        for index, layer in enumerate(encoding.layers):
            assert layer.ndim == 4 and layer.shape[0] == images.shape[0], (
                f"layer {index} has shape {tuple(layer.shape)}; expected (B, C, h, w)"
            )

    def test_gradients_reach_the_images(self, instance: Any) -> None:
        """The embedding and every layer, each on its own, carry gradients back to the images
        (the semantic loss reads the embedding, the geometric loss the layers: a detached one
        would silently switch its loss off)."""
        import torch

        images = self.make_images(instance)
        outputs = len(instance.encode(images).layers) + 1
        for index in range(outputs):
            leaf = images.clone().requires_grad_(True)
            encoding = instance.encode(leaf)
            part = encoding.embedding if index == 0 else encoding.layers[index - 1]
            what = "the embedding" if index == 0 else f"layer {index - 1}"
            assert part.requires_grad, f"{what} does not depend on the images (detached?)"
            direction = torch.randn(part.shape, generator=torch.Generator().manual_seed(index))
            (part * direction.to(part)).sum().backward()
            assert leaf.grad is not None and torch.isfinite(leaf.grad).all(), what
            assert leaf.grad.abs().sum() > 0, f"{what} does not depend on the images"

    def test_similarity_follows_the_picture(self, instance: Any) -> None:
        """The embedding of the sample frame is closer (cosine) to the next frame (the square
        moved one step) than to the frame turned upside down (the square elsewhere) or to an
        empty grey frame, by ``similarity_margin``: an embedding that ignores the image, or
        sees only its colours, cannot tell them apart."""
        import torch

        height, width = instance.input_size or (224, 224)
        frames = samples.sample_frames(samples.SAMPLE_FRAMES)
        moved_away = frames[0][::-1, ::-1].copy()
        grey = np.full_like(frames[0], 128)
        pictures = np.stack([frames[0], frames[1], moved_away, grey])
        images = torch.from_numpy(pictures).permute(0, 3, 1, 2).float().div(255)
        images = torch.nn.functional.interpolate(images, size=(height, width), mode="bilinear")
        with torch.no_grad():
            embedding = instance.encode(images).embedding.flatten(1).double()
        cosine = torch.nn.functional.cosine_similarity(embedding[:1], embedding[1:], dim=-1)
        near, far, empty = (float(c) for c in cosine)
        assert near > max(far, empty) + self.similarity_margin, (
            f"cosine similarity of the sample frame to the next frame {near:.4f}, to it upside "
            f"down {far:.4f}, to a grey frame {empty:.4f}: the next frame must be the most "
            f"similar, by {self.similarity_margin}"
        )

    def test_batch_invariance(self, instance: Any) -> None:
        """An image's result does not depend on the others in its batch (within ``batch_tolerance``
        for encoders, 1e-5 for rasterizers)."""
        import torch

        images = self.make_images(instance)
        with torch.no_grad():
            batch = instance.encode(images).embedding
            single = instance.encode(images[1:2]).embedding
        torch.testing.assert_close(batch[1:2], single, atol=self.batch_tolerance, rtol=0)

    def test_needs_no_network(self, instance: Any, monkeypatch: pytest.MonkeyPatch) -> None:
        """Encoding works with every socket refused (weights come from files, never a hub)."""
        import socket

        def refuse(*args: Any, **kwargs: Any) -> Any:
            raise AssertionError("the encoder tried to open a network connection")

        monkeypatch.setattr(socket, "socket", refuse)
        monkeypatch.setattr(socket, "create_connection", refuse)
        encoding = instance.encode(self.make_images(instance))
        assert encoding.embedding.shape[0] == 2

    def test_is_deterministic(self, instance: Any) -> None:
        """The same input gives the same output."""
        import torch

        images = self.make_images(instance)
        with torch.no_grad():
            torch.testing.assert_close(
                instance.encode(images).embedding, instance.encode(images).embedding
            )


class RasterizerContract(PluginContract):
    """Checks for ``rasterizer`` plugins: output range and shape, ink, gradients (float64
    gradcheck), batch invariance, determinism."""

    plugin_type = "rasterizer"
    canvas: tuple[int, int] = (32, 40)  # (H, W)
    gradcheck_canvas: tuple[int, int] = (12, 14)
    #: How far (px) a straight stroke's ink centre may be from the stroke (see the check).
    position_tolerance: float = 0.25
    #: How far a straight stroke's ink across may be from its width, relative: dmt's soft
    #: rasteriser is exact, a sigmoid edge of 0.5 px within 2%.
    width_tolerance: float = 0.1

    def make_scene(
        self, dtype: Any = None, canvas: tuple[int, int] | None = None
    ) -> tuple[Any, Any]:
        """Control points (B=2, S=3, 4, 2) and widths (B, S) on ``canvas`` (or ``self.canvas``)."""
        import torch

        generator = torch.Generator().manual_seed(0)
        height, width = canvas or self.canvas
        scale = torch.tensor([width, height], dtype=torch.float64)
        unit = torch.rand(2, 3, 4, 2, generator=generator, dtype=torch.float64)
        points = (0.2 + 0.6 * unit) * scale
        widths = torch.full((2, 3), 2.0, dtype=torch.float64)
        dtype = dtype or torch.float32
        return points.to(dtype), widths.to(dtype)

    def test_output_shape_and_range(self, instance: Any) -> None:
        """(B, 1 or 3, H, W) in [0, 1], finite, in the points' dtype."""
        import torch

        points, widths = self.make_scene()
        images = instance.render(points, widths, self.canvas)
        assert images.ndim == 4 and images.shape[0] == points.shape[0]
        assert tuple(images.shape[2:]) == self.canvas and images.shape[1] in (1, 3)
        assert images.dtype == points.dtype
        assert torch.isfinite(images).all()
        assert images.min() >= 0 and images.max() <= 1

    def test_opacity(self, instance: Any) -> None:
        """``opacity`` 1 draws as no opacity; 0 draws nothing; 0.5 draws lighter ink."""
        import torch

        points, widths = self.make_scene()
        plain = instance.render(points, widths, self.canvas)
        ones = torch.ones(widths.shape, dtype=widths.dtype)
        torch.testing.assert_close(
            instance.render(points, widths, self.canvas, opacity=ones), plain
        )
        empty = instance.render(points, widths, self.canvas, opacity=0 * ones)
        torch.testing.assert_close(empty, torch.ones_like(empty), atol=1e-4, rtol=0)
        half = instance.render(points, widths, self.canvas, opacity=0.5 * ones)
        assert half.min() > plain.min() + 0.1, "half opacity should draw lighter ink"

    def test_draws_ink_only_near_strokes(self, instance: Any) -> None:
        """Strokes leave ink; strokes far outside the canvas leave white paper (within 1e-4)."""
        import torch

        points, widths = self.make_scene()
        images = instance.render(points, widths, self.canvas)
        assert images.min() < 0.5, "strokes left no ink"
        outside = points + 10 * max(self.canvas)
        blank = instance.render(outside, widths, self.canvas)
        torch.testing.assert_close(blank, torch.ones_like(blank), atol=1e-4, rtol=0)

    def _line(self, instance: Any, vertical: bool, width: float) -> Any:
        """(H, W) ink (1 - paper) of one straight stroke: horizontal along y = 10 from x = 8
        to 32, or vertical along x = 30 from y = 6 to 26, of full width ``width``."""
        import torch

        if vertical:
            points = [[30.0, 6.0], [30.0, 12.0 + 2 / 3], [30.0, 19.0 + 1 / 3], [30.0, 26.0]]
        else:
            points = [[8.0, 10.0], [16.0, 10.0], [24.0, 10.0], [32.0, 10.0]]
        image = instance.render(torch.tensor([[points]]), torch.tensor([[width]]), self.canvas)
        return 1 - image[0].mean(0)

    def test_draws_where_the_points_are(self, instance: Any) -> None:
        """A straight stroke's ink is centred on it: x is the column, y the row (y grows
        downwards), pixel centres at integers; within ``position_tolerance`` px (a symmetric
        stroke's ink centre is exact up to rounding; the diffvg convention, pixel (i, j)
        spanning [i, i + 1), shows as 0.5 px)."""
        import torch

        height, width = self.canvas
        rows = torch.arange(height, dtype=torch.float32)[:, None].expand(height, width)
        columns = torch.arange(width, dtype=torch.float32)[None, :].expand(height, width)
        for vertical, expected in ((False, (20.0, 10.0)), (True, (30.0, 16.0))):
            ink = self._line(instance, vertical, 3.0)
            total = float(ink.sum())
            assert total > 0, "a 3 px stroke left no ink"
            centre = (float((ink * columns).sum()) / total, float((ink * rows).sum()) / total)
            off = max(abs(a - b) for a, b in zip(centre, expected, strict=True))
            assert off <= self.position_tolerance, (
                f"the {'vertical' if vertical else 'horizontal'} stroke through {expected} "
                f"(x, y) drew ink centred at ({centre[0]:.2f}, {centre[1]:.2f})"
            )

    def test_draws_the_declared_width(self, instance: Any) -> None:
        """``widths`` are full widths: across a straight stroke of width w the ink adds up to
        w pixels, within ``width_tolerance`` (relative; antialiasing spreads ink, it does not
        add any), for w = 2 and 5."""
        for width in (2.0, 5.0):
            across = float(self._line(instance, False, width)[:, 20].sum())
            assert abs(across - width) <= self.width_tolerance * width, (
                f"a stroke of width {width} px drew {across:.2f} px of ink across (half-widths"
                " read as widths would draw twice as much)"
            )

    def test_batch_invariance(self, instance: Any) -> None:
        """An image's result does not depend on the others in its batch (within ``batch_tolerance``
        for encoders, 1e-5 for rasterizers)."""
        import torch

        points, widths = self.make_scene()
        batch = instance.render(points, widths, self.canvas)
        single = instance.render(points[1:2], widths[1:2], self.canvas)
        torch.testing.assert_close(batch[1:2], single, atol=1e-5, rtol=0)

    def test_is_deterministic(self, instance: Any) -> None:
        """The same input gives the same output."""
        import torch

        points, widths = self.make_scene()
        first = instance.render(points, widths, self.canvas)
        torch.testing.assert_close(
            first, instance.render(points, widths, self.canvas), atol=0, rtol=0
        )

    def test_gradients_reach_points_and_widths(self, instance: Any) -> None:
        """Finite, non-zero gradients reach the control points and the widths."""
        import torch

        points, widths = self.make_scene()
        points.requires_grad_(True)
        widths.requires_grad_(True)
        instance.render(points, widths, self.canvas).sum().backward()
        for name, tensor in (("control points", points), ("widths", widths)):
            assert tensor.grad is not None, f"no gradient for {name}"
            assert torch.isfinite(tensor.grad).all(), f"non-finite gradient for {name}"
            assert tensor.grad.abs().sum() > 0, f"zero gradient for {name}"

    def test_float64_gradcheck(self, instance: Any) -> None:
        """Analytic gradients match finite differences on a small float64 scene."""
        import torch

        points, widths = self.make_scene(torch.float64, self.gradcheck_canvas)
        points, widths = points[:1, :2].clone(), widths[:1, :2].clone() + 0.5
        points.requires_grad_(True)
        widths.requires_grad_(True)

        def render(p: Any, w: Any) -> Any:
            return instance.render(p, w, self.gradcheck_canvas)

        assert torch.autograd.gradcheck(render, (points, widths), eps=1e-6, atol=1e-5, rtol=1e-3)


def _kit_encoding(images: Any) -> Encoding:
    """The loss checks' encoder: 4 x 4 average pooling (embedding: the pooled image; layers:
    the pooled and the full images). Linear, so a blend of two images encodes as the blend of
    their encodings and every distance grows with the blend."""
    import torch

    pooled = torch.nn.functional.avg_pool2d(images, 4)
    return Encoding(pooled.flatten(1), (pooled, images))


class LossContract(PluginContract):
    """Checks for ``loss`` plugins: a finite scalar, differentiable, deterministic, zero on a
    perfect match and growing with the mismatch.

    The checks build their contexts with :meth:`make_graded_context`: a mismatch of 0 is a
    sketch equal to its frames (same encodings) whose strokes move exactly with the tracks;
    a mismatch of 1 turns the sketch into another picture and moves the strokes three times
    as fast as the tracks. A loss may read any part of it.
    """

    plugin_type = "loss"
    #: False for a loss that is not zero when the sketch matches (a regulariser, say): the zero
    #: check is then skipped; growth with the mismatch is still checked.
    zero_at_match: bool = True
    #: How close to 0 the loss must be on a perfect match: float32 rounding of a mean.
    zero_tolerance: float = 1e-6

    def make_graded_context(self, mismatch: float) -> LossContext:
        """A context of 2 of 5 frames (64 x 64 px) whose every part is off by ``mismatch`` in
        [0, 1]: the sketch is ``(1 - m) frame + m other`` (the other picture: the frame upside
        down), the encodings are the kit's (:func:`_kit_encoding`), and the strokes move by
        ``1 + 2 m`` px a frame while the tracks (a 16 px grid) move by 1."""
        import torch

        from dmt_core.trajectory import control_points

        frames, rows = 5, [0, 3]
        pictures = torch.from_numpy(samples.sample_frames(frames, (64, 64))).float() / 255
        target = pictures[rows].permute(0, 3, 1, 2).contiguous()
        other = target.flip(-2)
        sketch = ((1 - mismatch) * target + mismatch * other).requires_grad_(True)
        ys, xs = torch.meshgrid(torch.arange(0, 64, 16.0), torch.arange(0, 64, 16.0), indexing="ij")
        grid = torch.stack([xs.reshape(-1), ys.reshape(-1)], -1)
        tracks = torch.stack([grid + torch.tensor([float(t), 0.0]) for t in range(frames)])
        start = torch.tensor(
            [[[10.0, 10], [20, 14], [30, 18], [40, 22]], [[12.0, 40], [20, 44], [28, 48], [36, 52]]]
        )
        travel = torch.tensor([(1 + 2 * mismatch) * (frames - 1), 0.0])
        coefficients = torch.stack([start, start + travel], dim=2)  # (S, 4, 2 coefficients, 2)
        times = torch.linspace(0, 1, frames)
        points = control_points(coefficients, times[rows]).requires_grad_(True)
        return LossContext(
            sketch=sketch,
            target=target,
            sketch_encoding=_kit_encoding(sketch),
            target_encoding=_kit_encoding(target),
            control_points=points,
            times=times[rows],
            frame_indices=tuple(rows),
            frame_times=times,
            points_at=lambda t: control_points(coefficients, t),
            track_positions=tracks,
            track_visible=torch.ones(tracks.shape[:2], dtype=torch.bool),
        )

    def make_context(self) -> LossContext:
        """The context the general checks use (default: mismatch 1)."""
        return self.make_graded_context(1.0)

    def make_matching_context(self) -> LossContext:
        """A context where the loss must be zero (default: mismatch 0)."""
        return self.make_graded_context(0.0)

    def test_returns_a_finite_scalar(self, instance: Any) -> None:
        """A finite 0-d tensor."""
        import torch

        value = instance(self.make_context())
        assert isinstance(value, torch.Tensor) and value.ndim == 0, "loss must be a 0-d tensor"
        assert torch.isfinite(value)

    def test_is_differentiable(self, instance: Any) -> None:
        """Gradients reach the sketch or the control points, finite and not all zero."""
        import torch

        context = self.make_context()
        instance(context).backward()
        leaves = [t for t in (context.sketch, context.control_points) if t is not None]
        grads = [t.grad for t in leaves if t.grad is not None]
        assert grads, "the loss does not depend on the sketch or the control points"
        assert all(torch.isfinite(g).all() for g in grads)
        assert any(g.abs().sum() > 0 for g in grads), "all gradients are zero"

    def test_is_deterministic(self, instance: Any) -> None:
        """The same input gives the same output."""
        first = instance(self.make_context()).item()
        second = instance(self.make_context()).item()
        assert first == second

    def test_zero_where_it_should_be(self, instance: Any) -> None:
        """On a perfect match the loss is 0 within ``zero_tolerance`` (a loss offset by a
        constant would still optimise the same, but its values would mislead every log and
        weight)."""
        if not self.zero_at_match:
            pytest.skip("declared not to be zero on a match (zero_at_match = False)")
        value = instance(self.make_matching_context()).item()
        assert abs(value) <= self.zero_tolerance, (
            f"{value:.3g} on a perfect match (sketch = frames, strokes moving with the tracks)"
        )

    def test_grows_with_the_mismatch(self, instance: Any) -> None:
        """Over mismatches 0, 0.25, 0.5, 1 the loss never falls and ends higher than it began
        (a negated loss would drive the sketch away from the frames)."""
        mismatches = (0.0, 0.25, 0.5, 1.0)
        values = [instance(self.make_graded_context(m)).item() for m in mismatches]
        rises = all(b >= a - self.zero_tolerance for a, b in itertools.pairwise(values))
        assert rises and values[-1] > values[0] + self.zero_tolerance, (
            f"loss at mismatches {mismatches}: {[f'{v:.4g}' for v in values]}; it must grow "
            "as the sketch departs from the frames"
        )


__all__ = [
    "EncoderContract",
    "ExporterContract",
    "LossContract",
    "MaskerContract",
    "RasterizerContract",
    "ReadBack",
    "TrackerContract",
]
