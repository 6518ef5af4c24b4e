"""Exporting a CLIP visual tower from its weights to the ``clip-onnx`` file contract.

The towers are ours (:mod:`dmt_plugins.encoders.clip_towers`, with the checkpoints' parameter
names); every size is read from the weights, and only the ViT head count (width / 64 in every
released CLIP ViT) and its activation (QuickGELU for OpenAI's weights, GELU for most open_clip
trainings) are conventions the caller may override.

The exported graph takes (B, 3, S, S) CLIP-normalised images and returns ``embedding`` (B, D) and
the maps the geometric loss compares: ``block<i>`` token maps (B, 1 + h * w, C) after ViT blocks,
or ``layer<i>`` feature maps (B, C, h, w) after ResNet stages (default layer2 and layer3, the
"layers 3 and 4" of CLIPasso and the paper, which count the stem as the first).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import torch

from dmt_core.errors import InputError
from dmt_plugins.encoders.clip_towers import (
    ACTIVATIONS,
    HEAD_WIDTH,
    ClipResNet,
    ClipResNetConfig,
    ClipVisionConfig,
    ClipVisionTransformer,
)


def visual_state_dict(
    state: Mapping[str, torch.Tensor], where: str
) -> tuple[str, dict[str, torch.Tensor]]:
    """(``"vit"`` or ``"resnet"``, the visual tower's parameters) from a full CLIP or
    visual-only state dict, prefixes (``visual.``, ``module.``, ...) removed."""
    anchors = [k for k in state if k.endswith("conv1.weight") and "layer" not in k]
    if not anchors:
        raise InputError(
            f"{where} has no CLIP visual tower (no 'visual.conv1.weight'); give an OpenAI or "
            "open_clip checkpoint"
        )
    prefix = min(anchors, key=len)[: -len("conv1.weight")]
    tower = {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
    return ("resnet" if "attnpool.c_proj.weight" in tower else "vit"), tower


def resnet_config_from_state_dict(state: Mapping[str, torch.Tensor]) -> ClipResNetConfig:
    """Sizes of a CLIP ResNet from the weights' shapes; heads = width * 32 / 64 as in CLIP."""
    try:
        width = state["conv1.weight"].shape[0] * 2
        tokens = state["attnpool.positional_embedding"].shape[0]
        embedding_dim = state["attnpool.c_proj.weight"].shape[0]
    except (KeyError, ValueError, IndexError) as error:
        raise InputError(f"not a CLIP ResNet tower: missing or mis-shaped {error}") from None
    layers = tuple(
        len({k.split(".")[1] for k in state if k.startswith(f"layer{stage}.")})
        for stage in range(1, 5)
    )
    grid = math.isqrt(tokens - 1)
    if grid * grid != tokens - 1 or 0 in layers:
        raise InputError(f"not a CLIP ResNet tower: {tokens} positions, stages of {layers} blocks")
    stages = (layers[0], layers[1], layers[2], layers[3])  # the four of range(1, 5)
    return ClipResNetConfig(width, stages, grid * 32, embedding_dim, width * 32 // HEAD_WIDTH)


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
) -> ClipVisionTransformer | ClipResNet:
    """The tower of a weights file, in eval mode. ``blocks``: ViT blocks (default depth/3 and
    2 depth/3) or ResNet stages (default 2 and 3) whose outputs the file will carry."""
    where = f"weights file {str(path)!r}"
    kind, state = visual_state_dict(read_weights(path), where)
    model: ClipVisionTransformer | ClipResNet
    if kind == "resnet":
        model = ClipResNet(resnet_config_from_state_dict(state), blocks or (2, 3))
    else:
        config = config_from_state_dict(state, heads, activation)
        if blocks is None:
            blocks = sorted({max(1, config.depth // 3), max(1, 2 * config.depth // 3)})
        model = ClipVisionTransformer(config, blocks)
    # BatchNorm's counters are bookkeeping of training, not part of the model.
    state = {k: v for k, v in state.items() if not k.endswith("num_batches_tracked")}
    missing, unexpected = model.load_state_dict(state, strict=False)
    missing = [k for k in missing if not k.endswith("num_batches_tracked")]
    if missing or unexpected:
        raise InputError(
            f"{where} does not match a CLIP {'ResNet' if kind == 'resnet' else 'ViT'}: missing "
            f"{sorted(missing)[:4]}, unexpected {sorted(unexpected)[:4]}"
        )
    return model.float().eval()


def export_tower(
    model: ClipVisionTransformer | ClipResNet, output: Path, dynamo: bool = False
) -> list[str]:
    """Write ``model`` as an ONNX file in the clip-onnx contract; returns its output names."""
    size = model.config.image_size
    label = "layer" if isinstance(model, ClipResNet) else "block"
    names = ["embedding", *(f"{label}{b}" for b in model.outputs)]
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
