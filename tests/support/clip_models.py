"""A tiny CLIP-like ViT visual tower, built and exported by the tests (no weights fetched)."""

from __future__ import annotations

import warnings
from pathlib import Path

import torch


class Block(torch.nn.Module):
    def __init__(self, width: int, heads: int) -> None:
        super().__init__()
        self.norm1 = torch.nn.LayerNorm(width)
        self.attention = torch.nn.MultiheadAttention(width, heads, batch_first=True)
        self.norm2 = torch.nn.LayerNorm(width)
        self.mlp = torch.nn.Sequential(
            torch.nn.Linear(width, 4 * width), torch.nn.GELU(), torch.nn.Linear(4 * width, width)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.norm1(x)
        x = x + self.attention(y, y, y, need_weights=False)[0]
        return x + self.mlp(self.norm2(x))


class TinyClipVisual(torch.nn.Module):
    """Patch embedding, class token, 3 blocks; returns the normalised embedding and the token
    maps after blocks 2 and 3 (B, 1 + h * w, C), as a CLIP export for dmt does."""

    def __init__(
        self, size: int = 64, patch: int = 16, width: int = 32, heads: int = 4, dim: int = 16
    ) -> None:
        super().__init__()
        torch.manual_seed(0)
        self.conv = torch.nn.Conv2d(3, width, patch, patch, bias=False)
        tokens = (size // patch) ** 2 + 1
        self.cls = torch.nn.Parameter(torch.randn(width) * 0.02)
        self.position = torch.nn.Parameter(torch.randn(tokens, width) * 0.02)
        self.pre = torch.nn.LayerNorm(width)
        self.blocks = torch.nn.ModuleList(Block(width, heads) for _ in range(3))
        self.post = torch.nn.LayerNorm(width)
        self.projection = torch.nn.Parameter(torch.randn(width, dim) / width**0.5)

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, ...]:
        x = self.conv(image).flatten(2).transpose(1, 2)  # (B, hw, C)
        cls = self.cls.expand(x.shape[0], 1, -1)
        x = self.pre(torch.cat([cls, x], dim=1) + self.position)
        maps = []
        for block in self.blocks:
            x = block(x)
            maps.append(x)
        embedding = self.post(x[:, 0]) @ self.projection
        embedding = embedding / torch.sqrt((embedding * embedding).sum(-1, keepdim=True))
        return embedding, maps[1], maps[2]


def export_tiny_clip(path: Path, dynamo: bool = False, size: int = 64) -> Path:
    model = TinyClipVisual(size=size).eval()
    image = torch.rand(2, 3, size, size)
    names = ["embedding", "layer2", "layer3"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if dynamo:
            torch.onnx.export(
                model,
                (image,),
                str(path),
                dynamo=True,
                input_names=["image"],
                output_names=names,
                dynamic_shapes={"image": {0: torch.export.Dim("batch", min=1, max=64)}},
            )
        else:
            torch.onnx.export(
                model,
                (image,),
                str(path),
                dynamo=False,
                opset_version=17,
                input_names=["image"],
                output_names=names,
                dynamic_axes={"image": {0: "B"}, **{n: {0: "B"} for n in names}},
            )
    return path
