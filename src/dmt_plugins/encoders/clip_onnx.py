"""The ``clip-onnx`` encoder: a user's CLIP visual tower as an ONNX file, differentiable.

File contract: one input, an image batch (B, 3, S, S) float32, CLIP-normalised; outputs: the
image embedding (B, D) and any intermediate activations the geometric loss should compare,
either (B, C, h, w) maps (ResNet towers) or (B, 1 + h * w, C) token maps (ViT towers; the class
token is dropped and the rest laid out on the h x w grid). Files from torch's classic exporter
(opset 17) and from its current dynamo exporter both load.

The sketch path runs the graph as torch code (:class:`OnnxGraph`), so gradients reach the
sketch; video frames, which need none, run through onnxruntime (:meth:`encode_targets`).
Preprocessing is CLIP's: resize the short side to ``size`` (bicubic), centre crop, normalise by
CLIP's mean and standard deviation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import torch

from dmt_core.errors import InputError, PluginError
from dmt_core.plugin.interfaces import BaseEncoder, Encoding
from dmt_core.plugin.options import option
from dmt_core.shape_checks import check_shape
from dmt_plugins.onnx_session import cpu_session

CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


@dataclass(frozen=True)
class ClipOnnxOptions:
    model: Path | None = option(None, "ONNX export of a CLIP visual tower (docs/encoders.md)")
    embedding: str = option("", "name of the embedding output (empty: the first (B, D) output)")
    layers: tuple[str, ...] = option(
        (), "outputs for the geometric loss (empty: all but the embedding)"
    )
    size: int = option(224, "input side the model expects", minimum=16)


class ClipOnnxEncoder(BaseEncoder):
    """CLIP from a user-supplied ONNX file; see the module for the file contract."""

    name: ClassVar[str] = "clip-onnx"
    summary: ClassVar[str] = (
        "CLIP visual tower from a user's ONNX file, differentiable (torch) and fast (ORT)"
    )
    Options: ClassVar[type] = ClipOnnxOptions

    def __init__(self, options: Any = None) -> None:
        super().__init__(options)
        self._graph: Any = None
        self._session: Any = None

    @property
    def input_size(self) -> tuple[int, int]:
        return (self.options.size, self.options.size)

    def validate(self) -> None:
        """Read and check the model file (before a run creates its outputs)."""
        self._load()

    def _load(self) -> None:
        if self._graph is not None:
            return
        from dmt_plugins.encoders.onnx_graph import OnnxGraph

        path = self.options.model
        if path is None:
            raise InputError(
                "encoder 'clip-onnx' needs its model: -O encoder.model=PATH.onnx; make one from "
                "CLIP weights with `dmt encoder export-clip WEIGHTS -o clip.onnx` "
                "(docs/encoders.md)"
            )
        if not Path(path).is_file():
            raise InputError(f"CLIP file {str(path)!r} does not exist")
        where = f"CLIP file {str(path)!r}"
        try:
            graph = OnnxGraph(path)
        except ValueError as error:
            raise PluginError(
                f"{where}: {error}; export with torch.onnx.export(..., opset_version=17) or report "
                "the operators"
            ) from None
        except PluginError:
            raise
        except Exception as error:  # onnx's parser raises its own types
            raise PluginError(f"{where} is not a readable ONNX model: {error}") from None
        shapes = {o.name: len(o.type.tensor_type.shape.dim) for o in graph.graph.output}
        if len(graph.input_names) != 1:
            raise PluginError(
                f"{where} must take one image input (B, 3, S, S); it takes {graph.input_names}"
            )
        embedding = self.options.embedding or next((n for n, r in shapes.items() if r == 2), "")
        if embedding not in shapes or shapes[embedding] != 2:
            raise PluginError(
                f"{where} needs an embedding output (B, D); outputs: "
                + ", ".join(f"{n} (rank {r})" for n, r in shapes.items())
            )
        layers = self.options.layers or tuple(n for n in graph.output_names if n != embedding)
        unknown = [n for n in layers if n not in shapes]
        if unknown:
            raise PluginError(
                f"{where} has no output {', '.join(unknown)}; outputs: {', '.join(shapes)}"
            )
        self._graph, self._embedding, self._layers = graph, embedding, layers

    def _preprocess(self, images: torch.Tensor) -> torch.Tensor:
        size = self.options.size
        height, width = images.shape[-2:]
        if (height, width) != (size, size):
            scale = size / min(height, width)
            resized = (max(size, round(height * scale)), max(size, round(width * scale)))
            images = torch.nn.functional.interpolate(
                images, size=resized, mode="bicubic", align_corners=False, antialias=True
            )
            top, left = (resized[0] - size) // 2, (resized[1] - size) // 2
            images = images[..., top : top + size, left : left + size]
        mean = torch.tensor(CLIP_MEAN, dtype=images.dtype, device=images.device).view(1, 3, 1, 1)
        std = torch.tensor(CLIP_STD, dtype=images.dtype, device=images.device).view(1, 3, 1, 1)
        return (images - mean) / std

    def _encoding(self, outputs: dict[str, Any]) -> Encoding:
        embedding = torch.as_tensor(outputs[self._embedding])
        embedding = torch.nn.functional.normalize(embedding, dim=-1)
        return Encoding(embedding, tuple(as_map(torch.as_tensor(outputs[n])) for n in self._layers))

    def encode(self, images: torch.Tensor) -> Encoding:
        """(B, 3, H, W) in [0, 1] -> Encoding, differentiably (the graph runs as torch code)."""
        check_shape(images, ("B", 3, "H", "W"), "images")
        self._load()
        self._graph.to(images.device)
        inputs = {self._graph.input_names[0]: self._preprocess(images.float())}
        return self._encoding(self._graph(**inputs))

    def encode_targets(self, images: torch.Tensor) -> Encoding:
        """The same encoding through onnxruntime, without gradients (video frames)."""
        self._load()
        if self._session is None:
            self._session = cpu_session(
                self.options.model, f"CLIP file {str(self.options.model)!r}"
            )
        with torch.no_grad():
            feed = self._preprocess(images.float()).cpu().numpy()
        names = [self._embedding, *self._layers]
        values = self._session.run(names, {self._graph.input_names[0]: feed})
        encoding = self._encoding(dict(zip(names, values, strict=True)))
        return Encoding(
            encoding.embedding.to(images.device),
            tuple(layer.to(images.device) for layer in encoding.layers),
        )


def as_map(value: torch.Tensor) -> torch.Tensor:
    """A layer output as (B, C, h, w): maps as they are; ViT tokens (B, 1 + h * w, C) without
    the class token on their grid; other token counts as (B, C, L, 1)."""
    if value.ndim == 4:
        return value
    if value.ndim != 3:
        raise PluginError(
            f"layer outputs must be (B, C, h, w) or (B, L, C), got {tuple(value.shape)}"
        )
    tokens = value.shape[1] - 1
    side = math.isqrt(tokens)
    if side * side == tokens:
        return value[:, 1:].transpose(1, 2).reshape(value.shape[0], value.shape[2], side, side)
    return value.transpose(1, 2).unsqueeze(-1)
