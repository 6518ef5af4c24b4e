"""Small but real implementations of the plugin types that have no builtin yet.

They exist to show that each contract passes for a correct plugin (and, in test_contract_kit,
fails for a broken one). They are deliberately simple, not placeholders: each does its job.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch

from dmt_core.data.animation import SketchAnimation
from dmt_core.data.atomic import atomic_path
from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.tracks import Tracks
from dmt_core.data.video import Video
from dmt_core.plugin.interfaces import (
    BaseEncoder,
    BaseExporter,
    BaseLoss,
    BaseRasterizer,
    BaseTracker,
    Encoding,
    LossContext,
)
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback, ProgressStage


@dataclass(frozen=True)
class PyrLKOptions:
    points: int = option(32, "corner features to track when no queries are given", minimum=1)
    window: int = option(15, "Lucas-Kanade window size in pixels", minimum=3)


class ForwardLKTracker(BaseTracker):
    """Forward-only pyramidal Lucas-Kanade from the first frame."""

    name: ClassVar[str] = "forward-lk"
    summary: ClassVar[str] = "forward-only pyramidal Lucas-Kanade (test reference)"
    Options: ClassVar[type] = PyrLKOptions

    def track(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        queries: np.ndarray | None = None,
        masks: np.ndarray | None = None,
        progress: ProgressCallback | None = None,
    ) -> Tracks:
        import cv2

        first, stop = frames.bounds(len(video))
        grey = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in video.frames(first, stop)]
        if queries is None:
            mask = None if masks is None else masks[0].astype(np.uint8) * 255
            found = cv2.goodFeaturesToTrack(grey[0], self.options.points, 0.01, 3, mask=mask)
            start = found.reshape(-1, 2).astype(np.float32)
            starts = np.zeros(len(start), int)
        else:
            start = np.asarray(queries, np.float32)[:, 1:3].copy()
            starts = np.asarray(queries)[:, 0].astype(int) - first
        positions = np.zeros((len(grey), len(start), 2), np.float32)
        visible = np.zeros((len(grey), len(start)), bool)
        size = (self.options.window, self.options.window)
        width, height = video.size
        with ProgressStage(progress, "tracking", total=len(grey)) as stage:
            for t in range(len(grey)):
                if t > 0:  # forward only: a point exists from its query's frame on
                    moved, status, _ = cv2.calcOpticalFlowPyrLK(
                        grey[t - 1],
                        grey[t],
                        positions[t - 1].reshape(-1, 1, 2),
                        None,
                        winSize=size,
                    )
                    positions[t] = moved.reshape(-1, 2)
                    inside = (
                        (positions[t, :, 0] >= -0.5)
                        & (positions[t, :, 0] <= width - 0.5)
                        & (positions[t, :, 1] >= -0.5)
                        & (positions[t, :, 1] <= height - 0.5)
                    )
                    visible[t] = visible[t - 1] & status.reshape(-1).astype(bool) & inside
                begins = starts == t
                positions[t, begins], visible[t, begins] = start[begins], True
                stage.advance()
        return Tracks(positions, visible, video.fps, video.size, first)


@dataclass(frozen=True)
class ConvEncoderOptions:
    channels: int = option(8, "feature channels per layer", minimum=1)
    seed: int = option(0, "seed of the random weights")


class RandomConvEncoder(BaseEncoder):
    """Two random conv layers and a pooled embedding: a stand-in feature extractor."""

    name: ClassVar[str] = "random-conv"
    summary: ClassVar[str] = "two seeded random conv layers (test reference)"
    Options: ClassVar[type] = ConvEncoderOptions
    input_size = (32, 32)

    def __init__(self, options: Any = None) -> None:
        super().__init__(options)
        generator = torch.Generator().manual_seed(self.options.seed)
        c = self.options.channels
        self.w1 = torch.randn(c, 3, 3, 3, generator=generator) / 3
        self.w2 = torch.randn(c, c, 3, 3, generator=generator) / (3 * c**0.5)

    def encode(self, images: torch.Tensor) -> Encoding:
        first = torch.relu(torch.nn.functional.conv2d(images, self.w1, stride=2, padding=1))
        second = torch.relu(torch.nn.functional.conv2d(first, self.w2, stride=2, padding=1))
        embedding = torch.nn.functional.normalize(second.mean(dim=(2, 3)), dim=1)
        return Encoding(embedding, (first, second))


@dataclass(frozen=True)
class DenseOptions:
    samples: int = option(32, "points sampled along each segment", minimum=2)
    softness: float = option(0.5, "edge softness in pixels", minimum=0.01)


class DenseRasterizer(BaseRasterizer):
    """Every pixel against every sampled curve point: simple, slow, differentiable."""

    name: ClassVar[str] = "dense"
    summary: ClassVar[str] = (
        "dense soft rasterizer, every pixel x every curve sample (test reference)"
    )
    Options: ClassVar[type] = DenseOptions

    def render(
        self,
        control_points: torch.Tensor,
        widths: torch.Tensor,
        size: tuple[int, int],
        opacity: torch.Tensor | None = None,
    ) -> torch.Tensor:
        height, width = size
        like = {"dtype": control_points.dtype, "device": control_points.device}
        u = torch.linspace(0, 1, self.options.samples, **like)
        basis = torch.stack([(1 - u) ** 3, 3 * u * (1 - u) ** 2, 3 * u**2 * (1 - u), u**3], dim=1)
        curve = torch.einsum("uk,bskc->bsuc", basis, control_points[:, :, :4])
        ys, xs = torch.meshgrid(
            torch.arange(height, **like),
            torch.arange(width, **like),
            indexing="ij",
        )
        pixels = torch.stack([xs, ys], dim=-1).reshape(1, 1, 1, -1, 2)
        distance = (curve.unsqueeze(3) - pixels).norm(dim=-1).amin(dim=2)  # (B, S, HW)
        alpha = torch.sigmoid((widths.unsqueeze(-1) / 2 - distance) / self.options.softness)
        if opacity is not None:
            alpha = alpha * opacity.unsqueeze(-1)
        ink = 1 - torch.prod(1 - alpha, dim=1)
        return (1 - ink).reshape(-1, 1, height, width)


class ImageL2Loss(BaseLoss):
    """Mean squared difference between sketch and target pixels."""

    name: ClassVar[str] = "image-l2"
    summary: ClassVar[str] = "mean squared pixel difference of sketch and frame (test reference)"

    def __call__(self, context: LossContext) -> torch.Tensor:
        return torch.mean((context.sketch - context.target) ** 2)


class JsonLinesExporter(BaseExporter):
    """One JSON line per output frame: ``{"t": seconds, "points": (S, P, 2)}`` after a header
    line ``{"fps", "canvas"}``: a format the contract kit has no reader for."""

    name: ClassVar[str] = "jsonl"
    summary: ClassVar[str] = "one JSON line of control points per frame"
    suffix: ClassVar[str] = ".jsonl"

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        times = animation.frame_times(fps)
        lines = [json.dumps({"fps": fps, "canvas": list(animation.canvas_size)})]
        for k, points in enumerate(animation.control_points(times)):
            lines.append(json.dumps({"t": k / fps, "points": points.round(3).tolist()}))
        with atomic_path(path) as temporary:
            temporary.write_text("\n".join(lines) + "\n", encoding="utf-8")
