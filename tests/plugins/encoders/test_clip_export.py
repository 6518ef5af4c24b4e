"""`dmt encoder export-clip`: a CLIP ViT checkpoint to the clip-onnx contract, offline."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_plugins.encoders.clip_export import (
    ClipResNet,
    ClipResNetConfig,
    ClipVisionConfig,
    ClipVisionTransformer,
    config_from_state_dict,
    load_tower,
    resnet_config_from_state_dict,
)
from dmt_plugins.encoders.clip_onnx import ClipOnnxEncoder
from tests.support.clip_models import TinyClipVisual

CONFIG = ClipVisionConfig(
    width=128, depth=3, patch=16, image_size=64, embedding_dim=32, heads=2, activation="gelu"
)


def random_tower(config: ClipVisionConfig = CONFIG) -> ClipVisionTransformer:
    torch.manual_seed(0)
    model = ClipVisionTransformer(config)
    with torch.no_grad():
        for parameter in model.parameters():
            parameter.normal_(0, 0.05)
    return model.eval()


def full_clip_state(model: ClipVisionTransformer) -> dict[str, torch.Tensor]:
    """As an open_clip CLIP checkpoint: the tower under ``visual.``, beside a text tower whose
    keys look like the visual ones (transformer.resblocks.*)."""
    state = {f"visual.{k}": v.contiguous() for k, v in model.state_dict().items()}
    state["transformer.resblocks.0.ln_1.weight"] = torch.ones(16)
    state["token_embedding.weight"] = torch.zeros(10, 16)
    return state


@pytest.fixture
def weights(tmp_path: Path) -> Path:
    from safetensors.torch import save_file

    path = tmp_path / "clip.safetensors"
    save_file(full_clip_state(random_tower()), str(path))
    return path


def test_sizes_are_read_from_the_weights() -> None:
    state = random_tower().state_dict()
    assert config_from_state_dict(state, activation="gelu") == CONFIG


def test_matches_an_independent_vit_with_torch_attention() -> None:
    """The tests' tiny CLIP (nn.MultiheadAttention, its own names) with its weights renamed
    into CLIP's: same embedding, so the attention written out here is the standard one."""
    reference = TinyClipVisual().eval()
    renames = {
        "conv.": "conv1.",
        "cls": "class_embedding",
        "position": "positional_embedding",
        "pre.": "ln_pre.",
        "post.": "ln_post.",
        "projection": "proj",
        "blocks.": "transformer.resblocks.",
        ".norm1.": ".ln_1.",
        ".norm2.": ".ln_2.",
        ".attention.": ".attn.",
        ".mlp.0.": ".mlp.c_fc.",
        ".mlp.2.": ".mlp.c_proj.",
    }
    state = {}
    for key, value in reference.state_dict().items():
        for old, new in renames.items():
            key = key.replace(old, new)
        state[key] = value
    config = config_from_state_dict(state, heads=4, activation="gelu")
    ours = ClipVisionTransformer(config, (2, 3))
    ours.load_state_dict(state, strict=True)
    image = torch.rand(2, 3, 64, 64)
    with torch.no_grad():
        expected = reference(image)
        got = ours.eval()(image)
    torch.testing.assert_close(torch.nn.functional.normalize(got[0], dim=-1), expected[0])
    torch.testing.assert_close(got[1], expected[1], atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("dynamo", [False, True], ids=["classic", "dynamo"])
def test_export_runs_in_clip_onnx_differentiably(
    weights: Path, tmp_path: Path, dynamo: bool
) -> None:
    output = tmp_path / "clip.onnx"
    args = ["encoder", "export-clip", str(weights), "-o", str(output), "--activation", "gelu"]
    result = CliRunner().invoke(cli, args + (["--dynamo"] if dynamo else []))
    assert result.exit_code == 0, result.output
    assert "3 blocks" in result.output and "block1, block2" in result.output
    encoder = ClipOnnxEncoder(ClipOnnxEncoder.Options(model=output, size=64))
    images = torch.rand(2, 3, 64, 64, requires_grad=True)
    encoding = encoder.encode(images)
    model = load_tower(weights, activation="gelu")
    with torch.no_grad():
        expected = model(encoder._preprocess(images.detach()))
    torch.testing.assert_close(
        encoding.embedding, torch.nn.functional.normalize(expected[0], dim=-1), atol=1e-5, rtol=0
    )
    assert [tuple(layer.shape) for layer in encoding.layers] == [(2, 128, 4, 4)] * 2
    targets = encoder.encode_targets(images.detach())
    torch.testing.assert_close(targets.embedding, encoding.embedding.detach(), atol=1e-5, rtol=0)
    encoding.embedding[:, 0].sum().backward()
    assert images.grad is not None and images.grad.abs().sum() > 0


def test_chosen_blocks_and_existing_output(weights: Path, tmp_path: Path) -> None:
    output = tmp_path / "clip.onnx"
    base = ["encoder", "export-clip", str(weights), "-o", str(output)]
    assert CliRunner().invoke(cli, [*base, "--blocks", "3"]).exit_code == 0
    again = CliRunner().invoke(cli, [*base, "--blocks", "3"])
    assert again.exit_code == 1 and "--force" in again.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.onnx", "clip.safetensors"]


@pytest.mark.parametrize(
    ("make", "args", "code", "message"),
    [
        (None, [], 1, "does not exist"),
        (lambda p: p.write_bytes(b"not a checkpoint"), [], 1, "neither a torch file"),
        (lambda p: torch.save({"fc.weight": torch.zeros(2, 2)}, p), [], 1, "no CLIP visual tower"),
        (
            lambda p: torch.save(
                {
                    "visual.conv1.weight": torch.zeros(8, 3, 3, 3),
                    "visual.attnpool.c_proj.weight": torch.zeros(2, 2),
                },
                p,
            ),
            [],
            1,
            "not a CLIP ResNet tower",
        ),
        (lambda p: torch.save({"x": [1, 2]}, p), [], 1, "state dict of tensors"),
        (
            lambda p: torch.save(full_clip_state(random_tower()), p),
            ["--blocks", "7"],
            1,
            "blocks 1..3",
        ),
        (
            lambda p: torch.save(full_clip_state(random_tower()), p),
            ["--blocks", "a,b"],
            2,
            "comma-separated",
        ),
        (
            lambda p: torch.save(full_clip_state(random_tower()), p),
            ["--heads", "3"],
            1,
            "do not divide",
        ),
    ],
    ids=[
        "missing",
        "garbage",
        "not-clip",
        "resnet",
        "not-tensors",
        "block-range",
        "blocks",
        "heads",
    ],
)
def test_bad_weights_get_one_line_errors(tmp_path: Path, make, args, code, message) -> None:
    path = tmp_path / "weights.bin"
    if make is not None:
        make(path)
    output = tmp_path / "out.onnx"
    result = CliRunner().invoke(
        cli, ["encoder", "export-clip", str(path), "-o", str(output), *args]
    )
    assert result.exit_code == code, result.output
    assert message in result.output
    assert "Traceback" not in result.output
    assert not output.exists()


def random_resnet() -> ClipResNet:
    torch.manual_seed(1)
    config = ClipResNetConfig(
        width=8, layers=(1, 2, 1, 1), image_size=64, embedding_dim=16, heads=4
    )
    model = ClipResNet(config)
    with torch.no_grad():
        for name, parameter in model.named_parameters():
            parameter.normal_(1.0 if name.endswith("bn3.weight") else 0, 0.1)
        for name, buffer in model.named_buffers():
            if name.endswith("running_var"):
                buffer.uniform_(0.5, 1.5)
            elif name.endswith("running_mean"):
                buffer.normal_(0, 0.1)
    return model.eval()


def test_resnet_towers_export_with_their_stage_maps(tmp_path: Path) -> None:
    model = random_resnet()
    state = {f"visual.{k}": v for k, v in model.state_dict().items()}
    assert resnet_config_from_state_dict(
        {k[7:]: v for k, v in state.items()}
    ) == dataclasses.replace(model.config, heads=8 * 32 // 64)
    weights = tmp_path / "rn.bin"
    torch.save(state, weights)
    output = tmp_path / "rn.onnx"
    result = CliRunner().invoke(cli, ["encoder", "export-clip", str(weights), "-o", str(output)])
    assert result.exit_code == 0, result.output
    assert "ResNet width 8, stages of 1/2/1/1 blocks" in result.output
    assert "layer2, layer3" in result.output
    encoder = ClipOnnxEncoder(ClipOnnxEncoder.Options(model=output, size=64))
    images = torch.rand(2, 3, 64, 64, requires_grad=True)
    encoding = encoder.encode(images)
    loaded = load_tower(weights)
    with torch.no_grad():
        expected = loaded(encoder._preprocess(images.detach()))
    torch.testing.assert_close(
        encoding.embedding, torch.nn.functional.normalize(expected[0], dim=-1), atol=1e-5, rtol=0
    )
    # layer2 is 1/8 of the input with 2 x 4 x width channels, layer3 1/16 with 4 x 4 x width.
    assert [tuple(m.shape) for m in encoding.layers] == [(2, 64, 8, 8), (2, 128, 4, 4)]
    encoding.layers[0].sum().backward()
    assert images.grad is not None and images.grad.abs().sum() > 0
