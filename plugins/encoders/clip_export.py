"""Exporting a CLIP ViT visual tower from its weights to the ``clip-onnx`` file contract.

CLIP's vision transformer is small enough to state here, so exporting needs neither open_clip
(whose import pulls in torchvision, which does not load beside every torch build) nor OpenAI's
package: :class:`ClipVisionTransformer` is the published architecture (patch convolution, class
token, learned positions, pre-norm residual attention blocks, class-token readout and
projection) with the parameter names of OpenAI's and open_clip's checkpoints, so their state
dicts load as they are. Every size (width, depth, patch, input side, embedding dimension) is
read from the weights; only the head count (width / 64 in every released CLIP ViT) and the
activation (QuickGELU for OpenAI's weights, GELU for most open_clip trainings) are conventions
the caller may override.

The exported graph takes (B, 3, S, S) CLIP-normalised images and returns ``embedding`` (B, D)
and ``block<i>`` token maps (B, 1 + h * w, C) after the chosen blocks, which ``clip-onnx`` uses
for the geometric loss.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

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
        batch, length, width = x.shape
        qkv = torch.nn.functional.linear(x, self.in_proj_weight, self.in_proj_bias)
        qkv = qkv.reshape(batch, length, 3, self.heads, width // self.heads).permute(2, 0, 3, 1, 4)
        q, k, v = qkv[0], qkv[1], qkv[2]  # (B, heads, L, C / heads)
        weights = torch.softmax(q @ k.transpose(-1, -2) * (width // self.heads) ** -0.5, dim=-1)
        mixed = (weights @ v).transpose(1, 2).reshape(batch, length, width)
        return self.out_proj(mixed)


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


def visual_state_dict(state: Mapping[str, torch.Tensor], where: str) -> dict[str, torch.Tensor]:
    """The visual tower's parameters from a full CLIP or visual-only state dict, prefixes
    (``visual.``, ``module.``, ...) removed."""
    if any("attnpool." in k for k in state):
        raise InputError(
            f"{where} is a CLIP ResNet tower; export-clip supports ViT towers (export a "
            "ResNet yourself to the contract in docs/encoders.md)"
        )
    anchors = [k for k in state if k.endswith("conv1.weight") and "layer" not in k]
    if not anchors:
        raise InputError(
            f"{where} has no CLIP ViT visual tower (no 'visual.conv1.weight'); give an "
            "OpenAI or open_clip checkpoint"
        )
    prefix = min(anchors, key=len)[: -len("conv1.weight")]
    return {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}


def config_from_state_dict(
    state: Mapping[str, torch.Tensor], heads: int | None = None, activation: str = "quick-gelu"
) -> ClipVisionConfig:
    """Sizes from the weights' shapes; ``heads`` defaults to width / 64."""
    try:
        width, _, patch, _ = state["conv1.weight"].shape
        tokens = state["positional_embedding"].shape[0]
        embedding_dim = state["proj"].shape[1]
    except (KeyError, ValueError, IndexError) as error:
        raise InputError(f"not a CLIP ViT visual tower: missing or mis-shaped {error}") from None
    depth = len({k.split(".")[2] for k in state if k.startswith("transformer.resblocks.")})
    grid = math.isqrt(tokens - 1)
    if grid * grid != tokens - 1:
        raise InputError(f"positional embedding has {tokens} rows, not 1 + a square grid")
    heads = heads or max(1, width // HEAD_WIDTH)
    if width % heads:
        raise InputError(f"{heads} heads do not divide the width {width}")
    if activation not in ACTIVATIONS:
        raise InputError(f"activation must be one of {', '.join(ACTIVATIONS)}")
    return ClipVisionConfig(width, depth, patch, grid * patch, embedding_dim, heads, activation)


def read_weights(path: Path) -> dict[str, torch.Tensor]:
    """A state dict from ``.safetensors`` or a torch file (read with ``weights_only=True``:
    nothing in the file can run code)."""
    path = Path(path)
    where = f"weights file {str(path)!r}"
    if not path.is_file():
        raise InputError(f"{where} does not exist")
    if path.suffix == ".safetensors":
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        try:
            return load_file(str(path))
        except (SafetensorError, OSError, ValueError) as error:
            raise InputError(f"{where} is not a readable safetensors file: {error}") from None
    import zipfile

    with open(path, "rb") as stream:
        legacy = stream.read(1) == b"\x80"  # a pickle protocol byte: torch's pre-1.6 format
    if not zipfile.is_zipfile(path) and not legacy:
        raise InputError(
            f"{where} is neither a torch file nor .safetensors; give an open_clip / OpenAI "
            "checkpoint (.safetensors, .bin or .pt)"
        )
    try:
        loaded = torch.load(path, map_location="cpu", weights_only=True)
    except RuntimeError as error:
        if "TorchScript" in str(error) or "constants.pkl" in str(error):
            raise InputError(
                f"{where} is a TorchScript archive (OpenAI's original .pt); use the "
                "open_clip safetensors or state-dict file of the same model"
            ) from None
        raise InputError(f"{where} is not a torch state dict: {error}") from None
    except Exception as error:  # pickle and zip errors of every kind
        raise InputError(f"{where} is not a torch state dict: {error}") from None
    if isinstance(loaded, dict) and isinstance(loaded.get("state_dict"), dict):
        loaded = loaded["state_dict"]
    if not isinstance(loaded, dict) or not all(torch.is_tensor(v) for v in loaded.values()):
        raise InputError(f"{where} does not hold a state dict of tensors")
    return loaded


def load_tower(
    path: Path,
    blocks: Sequence[int] | None = None,
    heads: int | None = None,
    activation: str = "quick-gelu",
) -> ClipVisionTransformer:
    """The tower of a weights file, in eval mode; ``blocks`` default to depth/3 and 2 depth/3."""
    where = f"weights file {str(path)!r}"
    state = visual_state_dict(read_weights(path), where)
    config = config_from_state_dict(state, heads, activation)
    if blocks is None:
        blocks = sorted({max(1, config.depth // 3), max(1, 2 * config.depth // 3)})
    model = ClipVisionTransformer(config, blocks)
    missing, unexpected = model.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise InputError(
            f"{where} does not match a CLIP ViT: missing {sorted(missing)[:4]}, unexpected "
            f"{sorted(unexpected)[:4]}"
        )
    return model.float().eval()


def export_tower(model: ClipVisionTransformer, output: Path, dynamo: bool = False) -> list[str]:
    """Write ``model`` as an ONNX file in the clip-onnx contract; returns its output names."""
    size = model.config.image_size
    names = ["embedding", *(f"block{b}" for b in model.outputs)]
    example = torch.zeros(2, 3, size, size)
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        if dynamo:
            torch.onnx.export(
                model,
                (example,),
                str(output),
                dynamo=True,
                # One self-contained file: a sidecar would be named after the temporary file.
                external_data=False,
                input_names=["image"],
                output_names=names,
                dynamic_shapes={"images": {0: torch.export.Dim("batch", min=1, max=1024)}},
            )
        else:
            torch.onnx.export(
                model,
                (example,),
                str(output),
                dynamo=False,
                opset_version=17,
                input_names=["image"],
                output_names=names,
                dynamic_axes={"image": {0: "B"}, **{n: {0: "B"} for n in names}},
            )
    return names
