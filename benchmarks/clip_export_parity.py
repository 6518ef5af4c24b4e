"""Does `dmt encoder export-clip` reproduce open_clip's own ViT? (random weights, no download)

open_clip cannot be installed beside torch builds whose torchvision does not load, so this
script imports open_clip's model code from an unpacked source tree (``pip download
open_clip_torch --no-deps`` and unzip), with a stand-in for the one torchvision class its
``utils`` module imports but a ViT never uses. It builds open_clip's ViT-B/32 visual tower with
random weights, loads its state dict into :class:`ClipVisionTransformer` (strictly: every name
must match) and compares the outputs, then exports to ONNX with both exporters and compares
the clip-onnx encoder (torch runner and onnxruntime) with open_clip.

    python benchmarks/clip_export_parity.py --open-clip-src DIR/open_clip [--output FILE.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import types
from pathlib import Path

import torch


def import_open_clip(source: Path):
    package = types.ModuleType("open_clip")
    package.__path__ = [str(source)]
    misc = types.ModuleType("torchvision.ops.misc")
    misc.FrozenBatchNorm2d = object  # only ResNet towers use it
    sys.modules.update(
        {
            "open_clip": package,
            "torchvision": types.ModuleType("torchvision"),
            "torchvision.ops": types.ModuleType("torchvision.ops"),
            "torchvision.ops.misc": misc,
        }
    )
    from open_clip.layers import QuickGELU
    from open_clip.modified_resnet import ModifiedResNet
    from open_clip.transformer import VisionTransformer

    return VisionTransformer, QuickGELU, ModifiedResNet


def resnet_parity(ModifiedResNet) -> dict:
    """open_clip's RN101 (random weights, random BatchNorm statistics) against ours, and
    through the export, with the stage maps the geometric loss uses."""
    from dmt_plugins.encoders.clip_export import (
        ClipResNet,
        export_tower,
        resnet_config_from_state_dict,
    )
    from dmt_plugins.encoders.clip_onnx import ClipOnnxEncoder

    torch.manual_seed(0)
    reference = ModifiedResNet(
        layers=[3, 4, 23, 3], output_dim=512, heads=32, image_size=224, width=64
    ).eval()
    with torch.no_grad():
        for name, buffer in reference.named_buffers():
            if name.endswith("running_var"):
                buffer.uniform_(0.5, 1.5)
            elif name.endswith("running_mean"):
                buffer.normal_(0, 0.1)
        for name, parameter in reference.named_parameters():
            if name.endswith("bn3.weight"):
                parameter.normal_(0.2, 0.05)  # open_clip starts them at 0
    state = {k: v for k, v in reference.state_dict().items() if "num_batches" not in k}
    ours = ClipResNet(resnet_config_from_state_dict(state), (2, 3)).eval()
    ours.load_state_dict(state, strict=True)
    images = torch.randn(2, 3, 224, 224)
    with torch.no_grad():
        expected = reference(images)
        got = ours(images)
    row = {
        "model": "open_clip ModifiedResNet, RN101 sizes, random weights",
        "tower_max_abs_error": float((got[0] - expected).abs().max()),
        "embedding_max_abs": float(expected.abs().max()),
    }
    with tempfile.TemporaryDirectory() as folder:
        output = Path(folder) / "rn101.onnx"
        export_tower(ours, output)
        encoder = ClipOnnxEncoder(ClipOnnxEncoder.Options(model=output))
        pixels = torch.rand(2, 3, 224, 224)
        with torch.no_grad():
            truth = torch.nn.functional.normalize(reference(encoder._preprocess(pixels)), dim=-1)
            runner = encoder.encode(pixels)
        session = encoder.encode_targets(pixels)
        row["torch_runner_max_abs_error"] = float((runner.embedding - truth).abs().max())
        row["onnxruntime_max_abs_error"] = float((session.embedding - truth).abs().max())
        row["layer_shapes"] = [list(m.shape) for m in runner.layers]
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--open-clip-src", type=Path, required=True)
    parser.add_argument(
        "--output", type=Path, default=Path("benchmarks/results/clip_export_parity.json")
    )
    args = parser.parse_args()
    from safetensors.torch import save_file

    from dmt_plugins.encoders.clip_export import ClipVisionTransformer, config_from_state_dict
    from dmt_plugins.encoders.clip_onnx import ClipOnnxEncoder

    VisionTransformer, QuickGELU, ModifiedResNet = import_open_clip(args.open_clip_src)
    torch.manual_seed(0)
    reference = VisionTransformer(
        image_size=224,
        patch_size=32,
        width=768,
        layers=12,
        heads=12,
        mlp_ratio=4.0,
        output_dim=512,
        act_layer=QuickGELU,
    ).eval()
    with torch.no_grad():
        for parameter in reference.parameters():
            parameter.add_(0.02 * torch.randn_like(parameter))
    state = reference.state_dict()
    ours = ClipVisionTransformer(config_from_state_dict(state), (4, 8)).eval()
    ours.load_state_dict(state, strict=True)
    images = torch.randn(4, 3, 224, 224)
    with torch.no_grad():
        expected = reference(images)
        tower_error = float((ours(images)[0] - expected).abs().max())
    result = {
        "benchmark": "clip_export_parity",
        "model": "open_clip VisionTransformer, ViT-B/32 sizes, QuickGELU, random weights",
        "tower_max_abs_error": tower_error,
        "embedding_max_abs": float(expected.abs().max()),
        "exports": {},
    }
    pixels = torch.rand(2, 3, 224, 224)
    with tempfile.TemporaryDirectory() as folder:
        weights = Path(folder) / "clip.safetensors"
        save_file({f"visual.{k}": v.contiguous() for k, v in state.items()}, str(weights))
        for exporter in ("classic", "dynamo"):
            output = Path(folder) / f"{exporter}.onnx"
            command = [sys.executable, "-m", "dmt_cli", "encoder", "export-clip", str(weights)]
            command += ["-o", str(output)] + (["--dynamo"] if exporter == "dynamo" else [])
            subprocess.run(command, check=True, capture_output=True)
            encoder = ClipOnnxEncoder(ClipOnnxEncoder.Options(model=output))
            with torch.no_grad():
                truth = torch.nn.functional.normalize(
                    reference(encoder._preprocess(pixels)), dim=-1
                )
                runner = encoder.encode(pixels).embedding
            session = encoder.encode_targets(pixels).embedding
            result["exports"][exporter] = {
                "torch_runner_max_abs_error": float((runner - truth).abs().max()),
                "onnxruntime_max_abs_error": float((session - truth).abs().max()),
            }
    result["resnet"] = resnet_parity(ModifiedResNet)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
