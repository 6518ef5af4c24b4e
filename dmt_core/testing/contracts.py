"""The six plugin contracts: behaviour checks per plugin type.

A plugin author writes, in their own test suite::

    from dmt_core.testing import ExporterContract

    class TestCsvExporter(ExporterContract):
        plugin = CsvExporter

and gets every check below plus the shared ones of :class:`~dmt_core.testing.base.PluginContract`.
Override the ``make_*`` methods to feed the checks other inputs.
"""

from __future__ import annotations

from dataclasses import dataclass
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
    """Checks for ``tracker`` plugins: shapes, dtypes, validity, queries, determinism."""

    plugin_type = "tracker"

    def make_queries(self, video: Video, frame: int = 0) -> np.ndarray:
        """(N, 3) queries (t, x, y) on the corners of the sample square in ``frame``."""
        x, y = samples.square_origin(frame)
        s = samples.SQUARE - 1
        corners = [[x, y], [x + s, y], [x, y + s], [x + s, y + s]]
        return np.array([[frame, cx, cy] for cx, cy in corners], np.float32)

    def test_tracks_cover_the_clip(self, instance: Any, video: Video) -> None:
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
        tracks = instance.track(video)
        seen = tracks.positions[tracks.visible]
        width, height = video.size
        assert np.isfinite(seen).all()
        assert (seen[:, 0] >= -0.5).all() and (seen[:, 0] <= width - 0.5).all()
        assert (seen[:, 1] >= -0.5).all() and (seen[:, 1] <= height - 0.5).all()

    def test_follows_the_given_queries(self, instance: Any, video: Video) -> None:
        queries = self.make_queries(video)
        tracks = instance.track(video, queries=queries)
        assert tracks.num_points == len(queries), "one track per query, in order"
        for n, (t, x, y) in enumerate(queries):
            frame = int(t)
            assert tracks.visible[frame, n], f"query {n} is not visible on its own frame"
            np.testing.assert_allclose(tracks.positions[frame, n], (x, y), atol=0.5)

    def test_accepts_masks(self, instance: Any, video: Video) -> None:
        masks = samples.sample_masks(len(video), video.size)
        tracks = instance.track(video, masks=masks)
        assert tracks.num_frames == len(video)

    def test_is_deterministic(self, instance: Any, video: Video) -> None:
        assert instance.track(video) == instance.track(video)

    def test_reports_progress(self, instance: Any, video: Video) -> None:
        recorder = _Recorder()
        instance.track(video, progress=recorder)
        assert recorder.updates, "no progress reported"
        assert recorder.updates[-1].done, "the last update must mark its stage done"

    def test_frame_range(self, instance: Any, video: Video) -> None:
        """``frames`` selects the range: tracks of its frames only, starting at its first
        frame, with queries given in video frame numbers; only those frames are decoded."""
        counting = CountingVideo(video)
        first, stop = SAMPLE_RANGE.bounds(len(video))
        queries = self.make_queries(video, first)
        tracks = instance.track(counting, SAMPLE_RANGE, queries=queries)
        assert tracks.num_frames == stop - first, f"{tracks.num_frames} frames for {stop - first}"
        assert tracks.first_frame == first, f"first_frame {tracks.first_frame}, expected {first}"
        assert tracks.size == video.size and not tracks.in_canvas
        np.testing.assert_allclose(tracks.positions[0], queries[:, 1:], atol=0.5)
        outside = sorted(set(counting.decoded) - set(range(first, stop)))
        assert not outside, f"decoded frames {outside} outside the range {SAMPLE_RANGE}"

    def test_frame_range_masks(self, instance: Any, video: Video) -> None:
        """Masks given with a range hold the range's frames only."""
        first, stop = SAMPLE_RANGE.bounds(len(video))
        masks = samples.sample_masks(len(video), video.size)[first:stop]
        tracks = instance.track(video, SAMPLE_RANGE, masks=masks)
        assert tracks.num_frames == stop - first

    def test_resize_factor_keeps_video_pixels(self, tmp_path: Path, video: Video) -> None:
        """Option ``scale`` (when the plugin has it) resizes frames before tracking; tracks stay
        in the video's own pixels."""
        self._check_options(tmp_path, video, scale=0.5)

    def _check_options(self, tmp_path: Path, video: Video, **values: Any) -> None:
        import dataclasses

        fields = {f.name for f in dataclasses.fields(self.plugin.Options)}
        if not set(values) <= fields:
            pytest.skip(
                f"not checked: the plugin has no {' / '.join(sorted(set(values) - fields))} option"
            )
        options = dataclasses.replace(self.make_options(tmp_path), **values)
        queries = self.make_queries(video, 1)
        tracks = self.plugin(options).track(video, queries=queries)
        assert tracks.num_frames == len(video) and tracks.size == video.size
        np.testing.assert_allclose(tracks.positions[1], queries[:, 1:], atol=0.5)


class MaskerContract(_VideoInput, PluginContract):
    """Checks for ``masker`` plugins: one (H, W) bool mask per frame, deterministic."""

    plugin_type = "masker"
    #: True when a frame's mask depends on that frame alone (False for maskers that reason over
    #: the clip, such as motion-based ones, whose masks of a range may differ).
    masks_are_per_frame: bool = True

    def test_one_bool_mask_per_frame(self, instance: Any, video: Video) -> None:
        masks = instance.masks(video)
        width, height = video.size
        assert isinstance(masks, np.ndarray)
        assert masks.shape == (len(video), height, width), f"got {masks.shape}"
        assert masks.dtype == np.bool_, f"got dtype {masks.dtype}"

    def test_is_deterministic(self, instance: Any, video: Video) -> None:
        np.testing.assert_array_equal(instance.masks(video), instance.masks(video))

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
        recorder = _Recorder()
        instance.masks(video, progress=recorder)
        assert recorder.updates and recorder.updates[-1].done


@dataclass(frozen=True)
class ReadBack:
    """What an exporter's output says about itself (see :meth:`ExporterContract.read_back`).

    Attributes:
        frames: the number of frames in the output (``None`` if the format has no frames).
        canvas_size: (W, H) the output declares.
    """

    frames: int | None
    canvas_size: tuple[int, int] | None


class ExporterContract(PluginContract):
    """Checks for ``exporter`` plugins: output written, atomic, deterministic, re-parsed."""

    plugin_type = "exporter"
    export_fps: float = 12.0

    def make_animation(self) -> SketchAnimation:
        return samples.sample_animation()

    def read_back(self, path: Path) -> ReadBack | None:
        """Parse the output at ``path``; return ``None`` to skip the re-parse checks."""
        return None

    def expected_canvas_size(self, animation: SketchAnimation) -> tuple[int, int]:
        """(W, H) the output should declare: the animation's canvas; an exporter that draws in
        another frame (``overlay``: the video's) overrides this."""
        return animation.canvas_size

    def _export(self, instance: Any, folder: Path, name: str = "out") -> Path:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}{instance.suffix}"
        instance.export(self.make_animation(), path, self.export_fps)
        return path

    def test_declares_a_suffix(self) -> None:
        suffix = self.plugin.suffix
        assert isinstance(suffix, str) and (suffix == "" or suffix.startswith(".")), (
            f"suffix must be '' (a folder) or start with '.', got {suffix!r}"
        )

    def test_writes_the_output(self, instance: Any, tmp_path: Path) -> None:
        path = self._export(instance, tmp_path / "a")
        assert path.exists(), f"nothing written at {path}"
        if path.is_file():
            assert path.stat().st_size > 0, "empty output file"
        else:
            assert any(path.iterdir()), "empty output folder"

    def test_leaves_no_temporary_files(self, instance: Any, tmp_path: Path) -> None:
        path = self._export(instance, tmp_path / "a")
        assert sorted(p.name for p in path.parent.iterdir()) == [path.name]

    def test_replaces_an_existing_output(self, instance: Any, tmp_path: Path) -> None:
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
        first = self._export(instance, tmp_path / "a")
        second = self._export(instance, tmp_path / "b")
        assert _snapshot(first) == _snapshot(second), "same input gave different bytes"

    def test_frame_count_and_canvas(self, instance: Any, tmp_path: Path) -> None:
        path = self._export(instance, tmp_path / "a")
        parsed = self.read_back(path)
        if parsed is None:
            pytest.skip(
                "frame count and canvas size of the output are not checked: override read_back()"
            )
        expected = self.make_animation().num_frames_at(self.export_fps)
        if parsed.frames is not None:
            assert parsed.frames == expected, f"{parsed.frames} frames; duration x fps = {expected}"
        if parsed.canvas_size is not None:
            expected_size = self.expected_canvas_size(self.make_animation())
            assert tuple(parsed.canvas_size) == expected_size, (
                f"output declares {tuple(parsed.canvas_size)}, expected {expected_size}"
            )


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

    def make_images(self, instance: Any) -> Any:
        import torch

        height, width = instance.input_size or (224, 224)
        generator = torch.Generator().manual_seed(0)
        return torch.rand(2, 3, height, width, generator=generator)

    def test_declares_its_input_size(self, instance: Any) -> None:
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
        import torch

        images = self.make_images(instance).requires_grad_(True)
        encoding = instance.encode(images)
        total = encoding.embedding.sum() + sum(layer.mean() for layer in encoding.layers)
        total.backward()
        assert images.grad is not None and torch.isfinite(images.grad).all()
        assert images.grad.abs().sum() > 0, "the encoding does not depend on the images"

    def test_batch_invariance(self, instance: Any) -> None:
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
        import torch

        points, widths = self.make_scene()
        images = instance.render(points, widths, self.canvas)
        assert images.min() < 0.5, "strokes left no ink"
        outside = points + 10 * max(self.canvas)
        blank = instance.render(outside, widths, self.canvas)
        torch.testing.assert_close(blank, torch.ones_like(blank), atol=1e-4, rtol=0)

    def test_batch_invariance(self, instance: Any) -> None:
        import torch

        points, widths = self.make_scene()
        batch = instance.render(points, widths, self.canvas)
        single = instance.render(points[1:2], widths[1:2], self.canvas)
        torch.testing.assert_close(batch[1:2], single, atol=1e-5, rtol=0)

    def test_is_deterministic(self, instance: Any) -> None:
        import torch

        points, widths = self.make_scene()
        first = instance.render(points, widths, self.canvas)
        torch.testing.assert_close(
            first, instance.render(points, widths, self.canvas), atol=0, rtol=0
        )

    def test_gradients_reach_points_and_widths(self, instance: Any) -> None:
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


class LossContract(PluginContract):
    """Checks for ``loss`` plugins: finite scalar, differentiable, deterministic."""

    plugin_type = "loss"

    def make_context(self) -> LossContext:
        """A small context whose sketch, encodings and control points carry gradients."""
        import torch

        generator = torch.Generator().manual_seed(0)
        sketch = torch.rand(2, 3, 16, 16, generator=generator, requires_grad=True)
        target = torch.rand(2, 3, 16, 16, generator=generator)
        points = (16 * torch.rand(2, 3, 4, 2, generator=generator)).requires_grad_(True)

        def encode(images: Any) -> Encoding:
            pooled = torch.nn.functional.avg_pool2d(images, 4)
            return Encoding(pooled.flatten(1), (pooled, images))

        return LossContext(
            sketch=sketch,
            target=target,
            sketch_encoding=encode(sketch),
            target_encoding=encode(target),
            control_points=points,
            times=torch.tensor([0.0, 1.0]),
        )

    def make_matching_context(self) -> LossContext | None:
        """A context where the loss must be zero (e.g. sketch == target); ``None`` skips."""
        return None

    def test_returns_a_finite_scalar(self, instance: Any) -> None:
        import torch

        value = instance(self.make_context())
        assert isinstance(value, torch.Tensor) and value.ndim == 0, "loss must be a 0-d tensor"
        assert torch.isfinite(value)

    def test_is_differentiable(self, instance: Any) -> None:
        import torch

        context = self.make_context()
        instance(context).backward()
        leaves = [t for t in (context.sketch, context.control_points) if t is not None]
        grads = [t.grad for t in leaves if t.grad is not None]
        assert grads, "the loss does not depend on the sketch or the control points"
        assert all(torch.isfinite(g).all() for g in grads)
        assert any(g.abs().sum() > 0 for g in grads), "all gradients are zero"

    def test_is_deterministic(self, instance: Any) -> None:
        first = instance(self.make_context()).item()
        second = instance(self.make_context()).item()
        assert first == second

    def test_zero_where_it_should_be(self, instance: Any) -> None:
        context = self.make_matching_context()
        if context is None:
            pytest.skip(
                "the loss is not checked to be zero on a perfect match: override "
                "make_matching_context()"
            )
        assert abs(instance(context).item()) < 1e-6


__all__ = [
    "EncoderContract",
    "ExporterContract",
    "LossContract",
    "MaskerContract",
    "RasterizerContract",
    "ReadBack",
    "TrackerContract",
]
