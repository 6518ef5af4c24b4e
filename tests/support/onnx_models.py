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


# -- a promptable segmenter, SAM 2's interface ---------------------------------------------------

#: The tiny segmenter's fixed input side S (SAM 2's is 1024).
SEGMENTER_SIDE = 128


class TinyImageEncoder(torch.nn.Module):
    """SAM 2's encoder interface: (1, 3, S, S) RGB 0..255 -> three feature maps (image_embed at
    S / 8, then two finer maps). Its features are the mean colour around each 2 x 2 cell and
    its grey-level texture (local standard deviation, times ``texture``), the finest at S / 2."""

    def __init__(self, texture: float = 2.0) -> None:
        super().__init__()
        self.texture = texture

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        pool = torch.nn.functional.avg_pool2d
        x = image / 255.0
        grey = x.mean(1, keepdim=True)
        mean, square = pool(grey, 2), pool(grey * grey, 2)
        texture = self.texture * torch.sqrt(torch.clamp(square - mean * mean, min=0))
        fine = torch.cat([pool(x, 2), texture], 1)
        return pool(fine, 4), fine, pool(fine, 2)


class TinyMaskDecoder(torch.nn.Module):
    """SAM 2's decoder interface: the encoder's maps, points (1, N, 2) in S x S pixels and labels
    (1, N) (1 on, 0 off, 2 / 3 a box's corners) -> mask logits (1, 1, S/2, S/2) and a score
    (1, 1). The object is what inside the box (grown by ``grow`` of its size) differs by more
    than ``tolerance`` from the ground along the grown box's edges; the score is how much of
    the box it fills, up to a quarter (1: an object is there; 0: the box holds only ground, the
    object was lost)."""

    def __init__(self, side: int = SEGMENTER_SIDE, tolerance: float = 0.02, grow: float = 0.15):
        super().__init__()
        self.side, self.tolerance, self.grow = side, tolerance, grow
        self.register_buffer("centres", (torch.arange(side // 2, dtype=torch.float32) + 0.5) * 2)
        self.register_buffer("along", torch.linspace(0, 1, 16))

    def forward(self, embed, fine, middle, coords, labels):
        corner = [(coords * (labels == k).float()[..., None]).sum(1)[0] for k in (2, 3)]
        has_box = torch.clamp((labels >= 2).float().sum(), max=1.0)
        full = torch.full((2,), float(self.side))
        low = has_box * corner[0]
        high = has_box * corner[1] + (1 - has_box) * full
        margin = (high - low) * self.grow
        low, high = low - margin, high + margin
        x = low[0] + self.along * (high[0] - low[0])
        y = low[1] + self.along * (high[1] - low[1])
        edges = torch.cat(
            [
                torch.stack([x, torch.full_like(x, 1.0) * low[1]], -1),
                torch.stack([x, torch.full_like(x, 1.0) * high[1]], -1),
                torch.stack([torch.full_like(y, 1.0) * low[0], y], -1),
                torch.stack([torch.full_like(y, 1.0) * high[0], y], -1),
            ]
        )
        grid = torch.clamp(edges / self.side * 2 - 1, -1, 1)[None, None]
        ground = torch.nn.functional.grid_sample(fine, grid, align_corners=False)[0, :, 0]
        # The median: where the grown box leaves the frame its edge may run over the object.
        middle_value = ground.sort(-1).values[:, ground.shape[-1] // 2]  # (aten.median: no ONNX)
        distance = ((fine[0] - middle_value[:, None, None]) ** 2).sum(0)  # (h, w)
        inside_x = (self.centres >= low[0]) & (self.centres <= high[0])
        inside_y = (self.centres >= low[1]) & (self.centres <= high[1])
        inside = (inside_y[:, None] & inside_x[None, :]).float()
        looks = (distance - self.tolerance) * 200
        found = (looks > 0).float() * inside
        score = torch.clamp(found.sum() / (0.25 * inside.sum() + 1.0), max=1.0)
        # Every input takes part in the graph (an exporter drops inputs nothing reads).
        keep = 1e-6 * (embed.mean() + middle.mean() + (labels == 1).float().sum())
        logits = torch.where(inside > 0, looks, torch.full_like(looks, -10.0)) + keep
        return logits[None, None], score.reshape(1, 1)


class TorchSegmenter:
    """The prompting code's :class:`~dmt_plugins.maskers.segmenter.Segmenter` over torch
    modules of the ONNX contract (the model the files were exported from), with the ONNX
    segmenter's own image, points and choice of mask, for parity checks."""

    def __init__(self, encoder: torch.nn.Module, decoder: torch.nn.Module, side: int) -> None:
        self.encoder, self.decoder, self.side = encoder.eval(), decoder.eval(), side

    def encode(self, frame):
        from dmt_plugins.maskers.segmenter import model_image

        with torch.no_grad():
            return self.encoder(torch.from_numpy(model_image(frame, self.side)))

    def decode(self, features, prompt, size):
        from dmt_plugins.maskers.segmenter import best_mask, model_points

        coords, labels = model_points(prompt, self.side, size)
        with torch.no_grad():
            masks, scores = self.decoder(
                *features, torch.from_numpy(coords), torch.from_numpy(labels)
            )[:2]
        return best_mask(masks.numpy(), scores.numpy(), size)


def segmenter_inputs(side: int = SEGMENTER_SIDE) -> tuple[torch.Tensor, ...]:
    return (torch.rand(1, 3, side, side) * 255,)


def export_by_the_sam2_recipe(
    encoder: torch.nn.Module, decoder: torch.nn.Module, folder: Path, side: int = SEGMENTER_SIDE
) -> tuple[Path, Path]:
    """Export a promptable segmenter exactly as docs/pipeline.md tells a SAM 2 user to: torch's
    current (dynamo) exporter, opset 18, the encoder's input side fixed, the decoder's point
    count open (``dynamic_shapes``), weights as external data beside each file. Returns the
    encoder's and the decoder's paths."""
    folder.mkdir(parents=True, exist_ok=True)
    encoder_path, decoder_path = folder / "encoder.onnx", folder / "decoder.onnx"
    image = segmenter_inputs(side)[0]
    with torch.no_grad():
        features = encoder(image)
    coords = torch.tensor([[[10.0, 12.0], [60.0, 70.0], [30.0, 40.0]]])
    labels = torch.tensor([[2, 3, 1]], dtype=torch.int64)
    points = torch.export.Dim("points", min=1, max=64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            encoder,
            (image,),
            str(encoder_path),
            opset_version=18,
            input_names=["image"],
            output_names=["image_embed", "high_res_0", "high_res_1"],
            external_data=True,
        )
        torch.onnx.export(
            decoder,
            (*features, coords, labels),
            str(decoder_path),
            opset_version=18,
            input_names=["image_embed", "high_res_0", "high_res_1", "point_coords", "point_labels"],
            output_names=["masks", "scores"],
            dynamic_shapes=(None, None, None, {1: points}, {1: points}),
            external_data=True,
        )
    return encoder_path, decoder_path


def export_tiny_segmenter(folder: Path, tolerance: float = 0.02) -> tuple[Path, Path]:
    return export_by_the_sam2_recipe(
        TinyImageEncoder().eval(), TinyMaskDecoder(tolerance=tolerance).eval(), folder
    )
