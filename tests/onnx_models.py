"""Small but real ONNX models the tests build and export themselves (no weights are fetched)."""

from __future__ import annotations

import warnings
from pathlib import Path

import torch


class TemplateTracker(torch.nn.Module):
    """Tracks each query by matching the grey patch around it on its own frame against every
    frame, over displacements up to ``radius`` pixels from the query position (sum of squared
    differences, soft arg-min). Follows the dmt ONNX tracker contract."""

    def __init__(self, radius: int = 12, stride: int = 1, patch: int = 3) -> None:
        super().__init__()
        steps = torch.arange(-radius, radius + 1, stride, dtype=torch.float32)
        dy, dx = torch.meshgrid(steps, steps, indexing="ij")
        self.register_buffer("shifts", torch.stack([dx.reshape(-1), dy.reshape(-1)], -1))
        around = torch.arange(-patch, patch + 1, dtype=torch.float32)
        py, px = torch.meshgrid(around, around, indexing="ij")
        self.register_buffer("patch", torch.stack([px.reshape(-1), py.reshape(-1)], -1))

    def _sample(self, image: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """image (B, 1, H, W), points (B, M, 2) pixels -> (B, M)."""
        height, width = image.shape[-2], image.shape[-1]
        # as_tensor: a traced size (legacy exporter) and a fixed int (dynamo) both work.
        scale = (
            torch.stack([torch.as_tensor(width - 1), torch.as_tensor(height - 1)]).to(points) / 2
        )
        grid = (points / scale - 1).unsqueeze(1)
        return (
            torch.nn.functional.grid_sample(image, grid, align_corners=True).squeeze(1).squeeze(1)
        )

    def forward(
        self, video: torch.Tensor, queries: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        grey = video[0].mean(1, keepdim=True) / 255.0  # (T, 1, H, W)
        frames = grey.shape[0]
        t = queries[0, :, 0].round().long()  # (N,)
        xy = queries[0, :, 1:]  # (N, 2)
        count = xy.shape[0]
        own = grey.index_select(0, t)  # (N, 1, H, W)
        template = self._sample(own, xy.unsqueeze(1) + self.patch.unsqueeze(0))  # (N, P)
        candidates = xy[:, None, None, :] + self.shifts[None, :, None, :] + self.patch[None, None]
        flat = candidates.reshape(1, -1, 2).expand(frames, -1, -1)
        seen = self._sample(grey, flat).reshape(frames, count, self.shifts.shape[0], -1)
        cost = ((seen - template[None, :, None, :]) ** 2).mean(-1)  # (T, N, K)
        weights = torch.softmax(-cost / 1e-4, dim=-1)
        motion = (weights.unsqueeze(-1) * self.shifts[None, None]).sum(-2)
        tracks = xy.unsqueeze(0) + motion
        best = cost.min(-1).values
        spread = template.var(-1).unsqueeze(0) + 1e-3
        visibility = (best / spread) < 0.5
        return tracks.unsqueeze(0), visibility.unsqueeze(0)


def tracker_inputs(frames: int, size: tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor]:
    """Example (video, queries) of the tracker contract to export with: ``frames`` random
    frames of ``size`` (W, H) and two queries."""
    width, height = size
    video = torch.rand(1, frames, 3, height, width) * 255
    return video, torch.tensor([[[0.0, 20.0, 20.0], [1.0, 30.0, 25.0]]])


def export_template_tracker(path: Path, frames: int = 4, size: tuple[int, int] = (64, 48)) -> Path:
    """Export :class:`TemplateTracker` to ``path`` with dynamic window, size and query count."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            TemplateTracker(),
            tracker_inputs(frames, size),
            str(path),
            dynamo=False,
            opset_version=17,
            input_names=["video", "queries"],
            output_names=["tracks", "visibility"],
            dynamic_axes={
                "video": {1: "T", 3: "H", 4: "W"},
                "queries": {1: "N"},
                "tracks": {1: "T", 2: "N"},
                "visibility": {1: "T", 2: "N"},
            },
        )
    return path


def export_by_the_cotracker_recipe(
    model: torch.nn.Module, path: Path, frames: int, size: tuple[int, int]
) -> Path:
    """Export ``model`` exactly as docs/trackers.md tells a CoTracker3 user to: torch's current
    (dynamo) exporter, opset 18, window and frame size fixed in the file, the query count open
    (``dynamic_shapes``; ``dynamic_axes`` is refused by it), weights in ``path.data`` beside."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            model,
            tracker_inputs(frames, size),
            str(path),
            opset_version=18,
            input_names=["video", "queries"],
            output_names=["tracks", "visibility"],
            dynamic_shapes={"video": None, "queries": {1: torch.export.Dim("N", min=1, max=4096)}},
            external_data=True,
        )
    return path


class WrongTracker(torch.nn.Module):
    """Takes a single image: violates the contract."""

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return image.mean((2, 3))


def export_wrong_model(path: Path) -> Path:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            WrongTracker(),
            (torch.rand(1, 3, 8, 8),),
            str(path),
            dynamo=False,
            opset_version=17,
            input_names=["image"],
            output_names=["features"],
        )
    return path


class BorderContrast(torch.nn.Module):
    """A salient-object model of the dmt masker contract: the object is what differs from the
    image's border colour (logits)."""

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        border = torch.cat(
            [image[..., 0, :], image[..., -1, :], image[..., :, 0], image[..., :, -1]], dim=-1
        )
        ground = border.mean(dim=-1, keepdim=True).unsqueeze(-1)  # (B, 3, 1, 1)
        difference = (image - ground).abs().sum(dim=1, keepdim=True)
        smooth = torch.nn.functional.avg_pool2d(difference, 5, stride=1, padding=2)
        return 40 * (smooth - 0.1)


def export_border_contrast(path: Path, size: int = 32) -> Path:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            BorderContrast(),
            (torch.rand(1, 3, size, size),),
            str(path),
            dynamo=False,
            opset_version=17,
            input_names=["image"],
            output_names=["logits"],
        )
    return path
