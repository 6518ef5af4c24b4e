"""Plugins with one bug planted each, to measure the contract kit
(tests/core/testing/test_planted_bugs.py).

Every variant is a working plugin (a builtin or a test reference) with a single change, the
kind of mistake a plugin author makes: time reversed, axes swapped, a detached output, a sign.
``PLANTED`` pairs each with the contract test class that runs it (the baseline's own class with
the plugin swapped) and the check that must fail.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dmt_core import SketchAnimation
from dmt_core.data.frames import WHOLE
from dmt_core.data.tracks import Tracks
from dmt_core.plugin.interfaces import Encoding, LossContext
from dmt_plugins.exporters.lottie import LottieExporter
from dmt_plugins.exporters.raster import GifExporter
from dmt_plugins.exporters.svg import AnimatedSvgExporter
from dmt_plugins.losses.terms import ConsistencyLoss, GeometricLoss, SemanticLoss
from dmt_plugins.maskers.files import FileMasker
from dmt_plugins.rasterizers.soft import SoftRasterizer
from dmt_plugins.trackers.lk import LucasKanadeTracker
from tests.core.testing.test_contracts_reference import TestJsonLinesExporter, TestRandomConvEncoder
from tests.plugins.exporters.test_exporters import TestAnimatedSvg, TestGif, TestLottie
from tests.plugins.losses.test_losses import TestConsistency, TestGeometric, TestSemantic
from tests.plugins.rasterizers.test_soft_rasterizer import TestSoftRasterizer
from tests.plugins.test_contracts_builtin import TestFileMasker
from tests.plugins.trackers.test_trackers import TestLucasKanade
from tests.support.reference_plugins import JsonLinesExporter, RandomConvEncoder

# -- trackers (baseline: lk) ---------------------------------------------------------------


def _with_positions(tracks: Tracks, positions: np.ndarray, **changes: Any) -> Tracks:
    return dataclasses.replace(tracks, positions=np.ascontiguousarray(positions), **changes)


class StaticTracker(LucasKanadeTracker):
    """Every point stays where it starts: the queries returned unchanged in every frame."""

    def track(self, video, frames=WHOLE, queries=None, masks=None, progress=None):
        tracks = super().track(video, frames, queries, masks, progress)
        start = tracks.positions[0]
        return _with_positions(tracks, np.broadcast_to(start, tracks.positions.shape))


class ReversedTimeTracker(LucasKanadeTracker):
    """Rows in reverse order (frame T - 1 first)."""

    def track(self, video, frames=WHOLE, queries=None, masks=None, progress=None):
        tracks = super().track(video, frames, queries, masks, progress)
        return dataclasses.replace(
            tracks, positions=tracks.positions[::-1].copy(), visible=tracks.visible[::-1].copy()
        )


class SwappedAxesTracker(LucasKanadeTracker):
    """(y, x) instead of (x, y)."""

    def track(self, video, frames=WHOLE, queries=None, masks=None, progress=None):
        tracks = super().track(video, frames, queries, masks, progress)
        return _with_positions(tracks, tracks.positions[..., ::-1])


class QueryFrameBlindTracker(LucasKanadeTracker):
    """Treats every query as if it were given on the range's first frame."""

    def track(self, video, frames=WHOLE, queries=None, masks=None, progress=None):
        if queries is not None:
            first = frames.bounds(len(video))[0]
            queries = np.column_stack([np.full(len(queries), first), queries[:, 1:]])
        return super().track(video, frames, queries, masks, progress)


class LazyOwnPointsTracker(LucasKanadeTracker):
    """Follows queries, but its own points (no queries given) never move."""

    def track(self, video, frames=WHOLE, queries=None, masks=None, progress=None):
        tracks = super().track(video, frames, queries, masks, progress)
        if queries is not None:
            return tracks
        return _with_positions(tracks, np.broadcast_to(tracks.positions[0], tracks.positions.shape))


# -- maskers (baseline: files, reading the sample square's masks) --------------------------


class InvertedMasker(FileMasker):
    """The background instead of the object."""

    def masks(self, video, frames=WHOLE, progress=None):
        return ~super().masks(video, frames, progress)


class LateMasker(FileMasker):
    """Each frame gets the previous frame's mask (the first keeps its own)."""

    def masks(self, video, frames=WHOLE, progress=None):
        found = super().masks(video, frames, progress)
        return np.concatenate([found[:1], found[:-1]])


class FirstMaskMasker(FileMasker):
    """The first frame's mask for every frame."""

    def masks(self, video, frames=WHOLE, progress=None):
        found = super().masks(video, frames, progress)
        return np.ascontiguousarray(np.broadcast_to(found[:1], found.shape))


class TransposedMasker(FileMasker):
    """(W, H) masks instead of (H, W)."""

    def masks(self, video, frames=WHOLE, progress=None):
        found = super().masks(video, frames, progress)
        return np.ascontiguousarray(found.transpose(0, 2, 1))


# -- encoders (baseline: the random-conv reference) ----------------------------------------


class BlindEmbeddingEncoder(RandomConvEncoder):
    """A fixed embedding whatever the image; its layers are right."""

    def encode(self, images: torch.Tensor) -> Encoding:
        encoding = super().encode(images)
        fixed = torch.ones_like(encoding.embedding).detach() / encoding.embedding.shape[1] ** 0.5
        return Encoding(fixed, encoding.layers)


class DetachedEmbeddingEncoder(RandomConvEncoder):
    """The embedding detached from the graph; the layers keep their gradients."""

    def encode(self, images: torch.Tensor) -> Encoding:
        encoding = super().encode(images)
        return Encoding(encoding.embedding.detach(), encoding.layers)


class DetachedLayersEncoder(RandomConvEncoder):
    """The layers detached from the graph; the embedding keeps its gradient."""

    def encode(self, images: torch.Tensor) -> Encoding:
        encoding = super().encode(images)
        return Encoding(encoding.embedding, tuple(layer.detach() for layer in encoding.layers))


class ColourOnlyEncoder(RandomConvEncoder):
    """An embedding of the mean colour only: differentiable, blind to where things are."""

    def encode(self, images: torch.Tensor) -> Encoding:
        encoding = super().encode(images)
        colour = torch.nn.functional.normalize(images.mean(dim=(2, 3)) + 0.1, dim=1)
        return Encoding(colour, encoding.layers)


class NarrowAtSizeEncoder(RandomConvEncoder):
    """Offers a copy at a smaller input whose embedding is narrower (fewer channels): the
    early steps' semantic loss would compare vectors of another width."""

    input_size = (64, 64)

    def at_size(self, size: int) -> RandomConvEncoder:
        smaller = RandomConvEncoder(dataclasses.replace(self.options, channels=4))
        smaller.input_size = (size, size)
        return smaller


# -- losses (baselines: the builtin terms) --------------------------------------------------


class NegatedGeometricLoss(GeometricLoss):
    """Minus the geometric loss: optimising it pushes the sketch away from the frames."""

    def __call__(self, context: LossContext) -> torch.Tensor:
        return -super().__call__(context)


class OffsetSemanticLoss(SemanticLoss):
    """The semantic loss plus one: same gradients, misleading values."""

    def __call__(self, context: LossContext) -> torch.Tensor:
        return super().__call__(context) + 1


class SimilaritySemanticLoss(SemanticLoss):
    """The cosine similarity itself, not the distance (a sign slip in 1 - cos)."""

    def __call__(self, context: LossContext) -> torch.Tensor:
        return 1 - super().__call__(context)


class StillnessConsistencyLoss(ConsistencyLoss):
    """Penalises any motion of the strokes instead of motion unlike the tracks'."""

    def __call__(self, context: LossContext) -> torch.Tensor:
        assert context.points_at is not None and context.control_points is not None
        later = context.points_at(torch.ones(1))
        return (later[0] - context.control_points[0]).square().mean() / 64**2


# -- rasterizers (baseline: soft) -----------------------------------------------------------


class SwappedAxesRasterizer(SoftRasterizer):
    """Reads control points as (y, x)."""

    def render(self, control_points, widths, size, opacity=None):
        return super().render(control_points.flip(-1), widths, size, opacity)


class HalfWidthRasterizer(SoftRasterizer):
    """Reads widths as half-widths (diffvg's stroke_width), drawing lines twice as wide."""

    def render(self, control_points, widths, size, opacity=None):
        return super().render(control_points, 2 * widths, size, opacity)


class UpsideDownRasterizer(SoftRasterizer):
    """y grows upwards (the origin at the bottom-left)."""

    def render(self, control_points, widths, size, opacity=None):
        return super().render(control_points, widths, size, opacity).flip(-2)


class CornerPixelRasterizer(SoftRasterizer):
    """diffvg's pixel convention, pixel (i, j) spanning [i, i + 1): half a pixel off dmt's."""

    def render(self, control_points, widths, size, opacity=None):
        return super().render(control_points - 0.5, widths, size, opacity)


# -- exporters (baselines: lottie, svg, gif) ------------------------------------------------


def _flipped(animation: SketchAnimation) -> SketchAnimation:
    coefficients = animation.coefficients.copy()
    coefficients[..., 1] = animation.canvas_size[1] - 1 - coefficients[..., 1]
    return dataclasses.replace(animation, coefficients=coefficients)


class FixedRateLottieExporter(LottieExporter):
    """Writes 12 frames a second whatever rate it is asked for."""

    def export(self, animation, path, fps):
        super().export(animation, path, 12.0)


class UpsideDownLottieExporter(LottieExporter):
    """Writes y upwards."""

    def export(self, animation, path, fps):
        super().export(_flipped(animation), path, fps)


class CentreOriginSvgExporter(AnimatedSvgExporter):
    """Forgets that SVG's pixel corners are at integers (writes dmt's coordinates as they are)."""

    def export(self, animation, path, fps):
        shifted = dataclasses.replace(animation, coefficients=animation.coefficients - 0.5)
        super().export(shifted, path, fps)


class UpsideDownGifExporter(GifExporter):
    """Draws the frames upside down."""

    def export(self, animation, path, fps):
        super().export(_flipped(animation), path, fps)


class ShortGifExporter(GifExporter):
    """Drops the last frame (a fencepost slip)."""

    def export(self, animation, path, fps):
        frames = animation.num_frames_at(fps)
        shorter = dataclasses.replace(
            animation, duration=animation.duration * (frames - 1) / frames
        )
        super().export(shorter, path, fps)


class ShortJsonLinesExporter(JsonLinesExporter):
    """Drops the last frame, in a format only its own test's reader knows."""

    def export(self, animation, path, fps):
        super().export(animation, path, fps)
        lines = Path(path).read_text().splitlines()
        Path(path).write_text("\n".join(lines[:-1]) + "\n")


@dataclass(frozen=True)
class Planted:
    """One broken plugin: the contract class that runs it, and the check that must fail."""

    plugin: type
    baseline: type  # the working plugin's contract test class
    check: str
    says: str  # a regular expression the check's failure message must match: its own reason

    @property
    def contract(self) -> type:
        return type(f"Test{self.plugin.__name__}", (self.baseline,), {"plugin": self.plugin})


PLANTED = (
    Planted(
        StaticTracker,
        TestLucasKanade,
        "test_follows_the_sample_motion",
        r"does not follow the motion",
    ),
    Planted(
        ReversedTimeTracker,
        TestLucasKanade,
        "test_follows_the_sample_motion",
        r"does not follow the motion",
    ),
    Planted(
        SwappedAxesTracker,
        TestLucasKanade,
        "test_follows_the_given_queries",
        r"are x and y swapped",
    ),
    Planted(
        QueryFrameBlindTracker,
        TestLucasKanade,
        "test_follows_queries_from_a_later_frame",
        r"does not follow the motion",
    ),
    Planted(
        LazyOwnPointsTracker,
        TestLucasKanade,
        "test_own_points_move_with_the_square",
        r"its points on the square moved by",
    ),
    Planted(
        InvertedMasker,
        TestFileMasker,
        "test_masks_the_moving_square",
        r"is it the object, not the background",
    ),
    Planted(
        LateMasker, TestFileMasker, "test_masks_the_moving_square", r"are the masks in frame order"
    ),
    Planted(
        FirstMaskMasker, TestFileMasker, "test_masks_the_moving_square", r"overlaps the square by"
    ),
    Planted(TransposedMasker, TestFileMasker, "test_one_bool_mask_per_frame", r"got \(8, 64, 48\)"),
    Planted(
        BlindEmbeddingEncoder,
        TestRandomConvEncoder,
        "test_gradients_reach_the_images",
        r"the embedding does not depend on the images",
    ),
    Planted(
        BlindEmbeddingEncoder,
        TestRandomConvEncoder,
        "test_similarity_follows_the_picture",
        r"the next frame must be the most similar",
    ),
    Planted(
        DetachedEmbeddingEncoder,
        TestRandomConvEncoder,
        "test_gradients_reach_the_images",
        r"the embedding does not depend on the images",
    ),
    Planted(
        DetachedLayersEncoder,
        TestRandomConvEncoder,
        "test_gradients_reach_the_images",
        r"layer 0 does not depend on the images",
    ),
    Planted(
        ColourOnlyEncoder,
        TestRandomConvEncoder,
        "test_similarity_follows_the_picture",
        r"the next frame must be the most similar",
    ),
    Planted(
        NarrowAtSizeEncoder,
        TestRandomConvEncoder,
        "test_at_size_is_none_or_the_encoder_smaller",
        r"at_size\(32\)'s embedding is \(2, 4\); expected \(2, 8\)",
    ),
    Planted(
        NegatedGeometricLoss,
        TestGeometric,
        "test_grows_with_the_mismatch",
        r"it must grow as the sketch departs",
    ),
    Planted(
        OffsetSemanticLoss, TestSemantic, "test_zero_where_it_should_be", r"on a perfect match"
    ),
    Planted(
        SimilaritySemanticLoss,
        TestSemantic,
        "test_grows_with_the_mismatch",
        r"it must grow as the sketch departs",
    ),
    Planted(
        StillnessConsistencyLoss,
        TestConsistency,
        "test_zero_where_it_should_be",
        r"on a perfect match",
    ),
    Planted(
        SwappedAxesRasterizer,
        TestSoftRasterizer,
        "test_draws_where_the_points_are",
        r"drew ink centred at \(10\.00",
    ),
    Planted(
        HalfWidthRasterizer,
        TestSoftRasterizer,
        "test_draws_the_declared_width",
        r"half-widths read as widths",
    ),
    Planted(
        UpsideDownRasterizer,
        TestSoftRasterizer,
        "test_draws_where_the_points_are",
        r"drew ink centred at \(20\.00, 21",
    ),
    Planted(
        CornerPixelRasterizer,
        TestSoftRasterizer,
        "test_draws_where_the_points_are",
        r"drew ink centred at \(19\.50, 9\.50",
    ),
    Planted(
        FixedRateLottieExporter,
        TestLottie,
        "test_follows_the_frame_rate",
        r"12 frames, expected 24",
    ),
    Planted(
        UpsideDownLottieExporter,
        TestLottie,
        "test_draws_where_the_strokes_are",
        r"control points read back are up to",
    ),
    Planted(
        CentreOriginSvgExporter,
        TestAnimatedSvg,
        "test_draws_where_the_strokes_are",
        r"control points read back are up to 0.50 px",
    ),
    Planted(
        UpsideDownGifExporter,
        TestGif,
        "test_draws_where_the_strokes_are",
        r"the first frame's ink is centred at",
    ),
    Planted(
        ShortGifExporter, TestGif, "test_frame_count_and_canvas", r"11 frames; duration x fps = 12"
    ),
    Planted(
        ShortJsonLinesExporter,
        TestJsonLinesExporter,
        "test_frame_count_and_canvas",
        r"11 frames; duration x fps = 12",
    ),
)


def run_check(contract: type, check: str, tmp_path: Path, monkeypatch: Any) -> None:
    """Run one check of a contract test class outside pytest's collection, giving it the
    fixtures it names (``instance``, ``video``, ``tmp_path``, ``monkeypatch``)."""
    import inspect

    suite = contract()
    method = getattr(suite, check)
    available = {"tmp_path": tmp_path, "monkeypatch": monkeypatch}
    wanted = inspect.signature(method).parameters
    if "instance" in wanted:
        available["instance"] = suite.make_plugin(tmp_path)
    if "video" in wanted:
        available["video"] = suite.make_video(tmp_path)
    method(**{name: available[name] for name in wanted})
