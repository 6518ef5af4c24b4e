"""CLIP's visual towers in torch, with the parameter names of OpenAI's and open_clip's
checkpoints, so that their state dicts load as they are (strictly).

Both are small enough to state here, so exporting needs neither open_clip (whose import pulls in
torchvision, which does not load beside every torch build) nor OpenAI's package:

- :class:`ClipVisionTransformer`: patch convolution, class token, learned positions, pre-norm
  residual attention blocks, class-token readout and projection (ViT-B/32, ViT-L/14, ...);
- :class:`ClipResNet`: OpenAI's modified ResNet (three-convolution stem, average-pool
  downsampling, attention pooling) (RN50, RN101, ...).

Attention is written out (no ``nn.MultiheadAttention`` or SDPA), so it exports to plain ONNX ops.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from dmt_core.errors import InputError

#: Width of one attention head in every released CLIP ViT (ViT-B/32 768 / 12, ViT-L/14 1024 / 16).
HEAD_WIDTH = 64
ACTIVATIONS = ("quick-gelu", "gelu")


@dataclass(frozen=True)
class ClipVisionConfig:
    """The sizes of a CLIP ViT visual tower (all but ``heads`` and ``activation`` are read from
    its weights by :func:`config_from_state_dict`)."""

    width: int
    depth: int
    patch: int
    image_size: int
    embedding_dim: int
    heads: int
    activation: str = "quick-gelu"


class QuickGelu(torch.nn.Module):
    """x * sigmoid(1.702 x): the GELU approximation OpenAI's CLIP weights were trained with."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * torch.sigmoid(1.702 * x)


def attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, heads: int) -> torch.Tensor:
    """Scaled dot-product attention of (B, L, C) queries, keys and values in ``heads`` heads."""
    batch, length, width = q.shape

    def split(x: torch.Tensor) -> torch.Tensor:
        return x.reshape(batch, x.shape[1], heads, width // heads).transpose(1, 2)

    q, k, v = split(q), split(k), split(v)  # (B, heads, L, C / heads)
    weights = torch.softmax(q @ k.transpose(-1, -2) * (width // heads) ** -0.5, dim=-1)
    return (weights @ v).transpose(1, 2).reshape(batch, length, width)


class SelfAttention(torch.nn.Module):
    """Multi-head self-attention with nn.MultiheadAttention's parameter names (``in_proj_weight``
    (3C, C), ``in_proj_bias``, ``out_proj``), written out so that it exports to plain ONNX ops
    (nn.MultiheadAttention's inference fast path has no ONNX form)."""

    def __init__(self, width: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.in_proj_weight = torch.nn.Parameter(torch.zeros(3 * width, width))
        self.in_proj_bias = torch.nn.Parameter(torch.zeros(3 * width))
        self.out_proj = torch.nn.Linear(width, width)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, L, C) -> (B, L, C)."""
        q, k, v = torch.nn.functional.linear(x, self.in_proj_weight, self.in_proj_bias).chunk(3, -1)
        return self.out_proj(attention(q, k, v, self.heads))


class ResidualAttentionBlock(torch.nn.Module):
    """Pre-norm block: x + attn(ln_1(x)), then x + mlp(ln_2(x)); x is (B, L, C)."""

    def __init__(self, width: int, heads: int, activation: str) -> None:
        super().__init__()
        self.ln_1 = torch.nn.LayerNorm(width)
        self.attn = SelfAttention(width, heads)
        self.ln_2 = torch.nn.LayerNorm(width)
        self.mlp = torch.nn.Sequential()
        self.mlp.add_module("c_fc", torch.nn.Linear(width, 4 * width))
        self.mlp.add_module("gelu", QuickGelu() if activation == "quick-gelu" else torch.nn.GELU())
        self.mlp.add_module("c_proj", torch.nn.Linear(4 * width, width))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.ln_1(x)
        x = x + self.attn(y)
        return x + self.mlp(self.ln_2(x))


class Blocks(torch.nn.Module):
    """Holds the blocks under ``resblocks`` so checkpoint names (transformer.resblocks.i) match."""

    def __init__(self, config: ClipVisionConfig) -> None:
        super().__init__()
        self.resblocks = torch.nn.ModuleList(
            ResidualAttentionBlock(config.width, config.heads, config.activation)
            for _ in range(config.depth)
        )


class ClipVisionTransformer(torch.nn.Module):
    """CLIP's ViT visual tower; ``forward`` returns the embedding (B, D) and the token maps
    (B, 1 + h * w, C) after each block listed in ``outputs`` (1-based block numbers)."""

    def __init__(self, config: ClipVisionConfig, outputs: Sequence[int] = ()) -> None:
        super().__init__()
        self.config = config
        bad = [b for b in outputs if not 1 <= b <= config.depth]
        if bad:
            raise InputError(f"blocks {bad} do not exist: this tower has blocks 1..{config.depth}")
        self.outputs = tuple(outputs)
        width, grid = config.width, config.image_size // config.patch
        self.conv1 = torch.nn.Conv2d(3, width, config.patch, config.patch, bias=False)
        self.class_embedding = torch.nn.Parameter(torch.zeros(width))
        self.positional_embedding = torch.nn.Parameter(torch.zeros(grid * grid + 1, width))
        self.ln_pre = torch.nn.LayerNorm(width)
        self.transformer = Blocks(config)
        self.ln_post = torch.nn.LayerNorm(width)
        self.proj = torch.nn.Parameter(torch.zeros(width, config.embedding_dim))

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """(B, 3, S, S) CLIP-normalised -> (embedding (B, D), *token maps (B, 1 + h * w, C))."""
        x = self.conv1(images).flatten(2).transpose(1, 2)  # (B, h * w, C)
        token = self.class_embedding.to(x.dtype).expand(x.shape[0], 1, -1)
        x = self.ln_pre(torch.cat([token, x], dim=1) + self.positional_embedding)
        maps = []
        for number, block in enumerate(self.transformer.resblocks, start=1):
            x = block(x)
            if number in self.outputs:
                maps.append(x)
        embedding = self.ln_post(x[:, 0]) @ self.proj
        return (embedding, *maps)


@dataclass(frozen=True)
class ClipResNetConfig:
    """The sizes of a CLIP ResNet visual tower (read from its weights by
    :func:`~dmt_plugins.encoders.clip_export.resnet_config_from_state_dict`)."""

    width: int
    layers: tuple[int, int, int, int]
    image_size: int
    embedding_dim: int
    heads: int


class Bottleneck(torch.nn.Module):
    """ResNet bottleneck whose stride is an average pool before the last 1 x 1 convolution (and
    before the shortcut's), as in CLIP."""

    expansion = 4

    def __init__(self, inplanes: int, planes: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = torch.nn.Conv2d(inplanes, planes, 1, bias=False)
        self.bn1 = torch.nn.BatchNorm2d(planes)
        self.conv2 = torch.nn.Conv2d(planes, planes, 3, padding=1, bias=False)
        self.bn2 = torch.nn.BatchNorm2d(planes)
        self.pool = torch.nn.AvgPool2d(stride) if stride > 1 else torch.nn.Identity()
        self.conv3 = torch.nn.Conv2d(planes, planes * self.expansion, 1, bias=False)
        self.bn3 = torch.nn.BatchNorm2d(planes * self.expansion)
        self.downsample: torch.nn.Module | None = None
        if stride > 1 or inplanes != planes * self.expansion:
            self.downsample = torch.nn.Sequential()
            self.downsample.add_module("-1", torch.nn.AvgPool2d(stride))
            self.downsample.add_module("0", torch.nn.Conv2d(inplanes, planes * 4, 1, bias=False))
            self.downsample.add_module("1", torch.nn.BatchNorm2d(planes * self.expansion))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = torch.relu(self.bn1(self.conv1(x)))
        out = torch.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(self.pool(out)))
        identity = x if self.downsample is None else self.downsample(x)
        return torch.relu(out + identity)


class AttentionPool(torch.nn.Module):
    """CLIP's readout: the mean token joins the spatial tokens, positions are added, and the
    mean token's attention output, projected, is the embedding."""

    def __init__(self, grid: int, width: int, heads: int, output: int) -> None:
        super().__init__()
        self.positional_embedding = torch.nn.Parameter(torch.zeros(grid * grid + 1, width))
        self.k_proj = torch.nn.Linear(width, width)
        self.q_proj = torch.nn.Linear(width, width)
        self.v_proj = torch.nn.Linear(width, width)
        self.c_proj = torch.nn.Linear(width, output)
        self.heads = heads

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, h, w) -> (B, D)."""
        x = x.flatten(2).transpose(1, 2)  # (B, h * w, C)
        x = torch.cat([x.mean(dim=1, keepdim=True), x], dim=1) + self.positional_embedding
        mixed = attention(self.q_proj(x), self.k_proj(x), self.v_proj(x), self.heads)
        return self.c_proj(mixed)[:, 0]


class ClipResNet(torch.nn.Module):
    """CLIP's modified ResNet; ``forward`` returns the embedding (B, D) and the feature maps
    (B, C, h, w) after each stage listed in ``outputs`` (1-4: layer1 ... layer4)."""

    def __init__(self, config: ClipResNetConfig, outputs: Sequence[int] = ()) -> None:
        super().__init__()
        self.config = config
        bad = [s for s in outputs if not 1 <= s <= 4]
        if bad:
            raise InputError(f"stages {bad} do not exist: a CLIP ResNet has stages 1..4")
        self.outputs = tuple(outputs)
        width = config.width
        self.conv1 = torch.nn.Conv2d(3, width // 2, 3, stride=2, padding=1, bias=False)
        self.bn1 = torch.nn.BatchNorm2d(width // 2)
        self.conv2 = torch.nn.Conv2d(width // 2, width // 2, 3, padding=1, bias=False)
        self.bn2 = torch.nn.BatchNorm2d(width // 2)
        self.conv3 = torch.nn.Conv2d(width // 2, width, 3, padding=1, bias=False)
        self.bn3 = torch.nn.BatchNorm2d(width)
        self.avgpool = torch.nn.AvgPool2d(2)
        inplanes = width
        for stage, blocks in enumerate(config.layers, start=1):
            planes = width * 2 ** (stage - 1)
            stride = 1 if stage == 1 else 2
            layer = [Bottleneck(inplanes, planes, stride)]
            inplanes = planes * Bottleneck.expansion
            layer += [Bottleneck(inplanes, planes) for _ in range(1, blocks)]
            self.add_module(f"layer{stage}", torch.nn.Sequential(*layer))
        self.attnpool = AttentionPool(
            config.image_size // 32, width * 32, config.heads, config.embedding_dim
        )

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """(B, 3, S, S) CLIP-normalised -> (embedding (B, D), *feature maps (B, C, h, w))."""
        x = torch.relu(self.bn1(self.conv1(images)))
        x = torch.relu(self.bn2(self.conv2(x)))
        x = self.avgpool(torch.relu(self.bn3(self.conv3(x))))
        maps = []
        for stage in range(1, 5):
            x = getattr(self, f"layer{stage}")(x)
            if stage in self.outputs:
                maps.append(x)
        return (self.attnpool(x), *maps)
