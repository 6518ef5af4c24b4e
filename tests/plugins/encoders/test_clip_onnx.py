"""The differentiable ONNX runner and the ``clip-onnx`` encoder, on models the tests build."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
from onnx import TensorProto, helper

from dmt_core import InputError, PluginError
from dmt_core.testing import EncoderContract
from dmt_plugins.encoders.clip_onnx import CLIP_MEAN, CLIP_STD, ClipOnnxEncoder
from dmt_plugins.encoders.onnx_graph import OnnxGraph, unsupported_ops
from tests.support.clip_models import TinyClipVisual, export_tiny_clip


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("clip")
    return {
        "classic": export_tiny_clip(folder / "classic.onnx"),
        "dynamo": export_tiny_clip(folder / "dynamo.onnx", dynamo=True),
    }


class TestClipOnnx(EncoderContract):
    plugin = ClipOnnxEncoder
    distribution = "dmt-sketch"

    def make_options(self, tmp_path: Path):
        return ClipOnnxEncoder.Options(model=export_tiny_clip(tmp_path / "clip.onnx"), size=64)

    def test_default_options_construct(self) -> None:
        # The default options name no model; construction is lazy, use fails clearly.
        encoder = self.plugin(self.plugin.Options())
        with pytest.raises(InputError, match=r"needs its model: .*`dmt encoder export-clip"):
            encoder.encode(torch.rand(1, 3, 64, 64))


@pytest.mark.parametrize("kind", ["classic", "dynamo"])
def test_both_exporters_match_onnxruntime_and_the_torch_model(
    exported: dict[str, Path], kind: str
) -> None:
    encoder = ClipOnnxEncoder(ClipOnnxEncoder.Options(model=exported[kind], size=64))
    images = torch.rand(3, 3, 64, 64, generator=torch.Generator().manual_seed(0))
    ours = encoder.encode(images)
    theirs = encoder.encode_targets(images)
    torch.testing.assert_close(ours.embedding, theirs.embedding, atol=1e-5, rtol=0)
    for mine, other in zip(ours.layers, theirs.layers, strict=True):
        assert mine.shape == (3, 32, 4, 4)
        torch.testing.assert_close(mine, other, atol=1e-4, rtol=0)
    # Gradients with respect to the sketch equal the original torch model's.
    sketch = images.clone().requires_grad_(True)
    encoding = encoder.encode(sketch)
    (encoding.embedding[:, 0].sum() + encoding.layers[-1].square().mean()).backward()
    reference = images.clone().requires_grad_(True)
    mean = torch.tensor(CLIP_MEAN).view(1, 3, 1, 1)
    std = torch.tensor(CLIP_STD).view(1, 3, 1, 1)
    embedding, _, last = TinyClipVisual().eval()((reference - mean) / std)
    tokens = last[:, 1:].transpose(1, 2).reshape(3, 32, 4, 4)
    (
        torch.nn.functional.normalize(embedding, dim=-1)[:, 0].sum() + tokens.square().mean()
    ).backward()
    torch.testing.assert_close(sketch.grad, reference.grad, atol=1e-4, rtol=0)


def test_preprocessing_resizes_and_crops() -> None:
    encoder = ClipOnnxEncoder(ClipOnnxEncoder.Options(size=32))
    out = encoder._preprocess(torch.ones(1, 3, 48, 64))
    assert out.shape == (1, 3, 32, 32)
    torch.testing.assert_close(
        out[0, :, 0, 0], (1 - torch.tensor(CLIP_MEAN)) / torch.tensor(CLIP_STD)
    )


def test_bad_files_are_refused_with_reasons(tmp_path: Path) -> None:
    text = tmp_path / "text.onnx"
    text.write_text("not onnx")
    with pytest.raises(PluginError, match="not an ONNX model"):
        ClipOnnxEncoder(ClipOnnxEncoder.Options(model=text)).encode(torch.rand(1, 3, 16, 16))
    exotic = tmp_path / "exotic.onnx"
    node = helper.make_node("Hardmax", ["x"], ["y"])
    graph = helper.make_graph(
        [node],
        "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 4])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 4])],
    )
    onnx.save(helper.make_model(graph), str(exotic))
    with pytest.raises(PluginError, match="not supported by dmt's ONNX runner: Hardmax"):
        ClipOnnxEncoder(ClipOnnxEncoder.Options(model=exotic)).encode(torch.rand(1, 3, 16, 16))
    with pytest.raises(InputError, match="does not exist"):
        ClipOnnxEncoder(ClipOnnxEncoder.Options(model=tmp_path / "none.onnx")).encode(
            torch.rand(1, 3, 8, 8)
        )


def run_both(
    folder: Path,
    nodes: list,
    inputs: dict[str, np.ndarray],
    outputs: list[str],
    opset: int = 17,
    initializers: list | tuple = (),
) -> None:
    """Run a one-or-few-node graph in onnxruntime and in dmt's runner; compare outputs."""
    graph = helper.make_graph(
        nodes,
        "g",
        [
            helper.make_tensor_value_info(k, helper.np_dtype_to_tensor_dtype(v.dtype), v.shape)
            for k, v in inputs.items()
        ],
        [helper.make_tensor_value_info(o, TensorProto.FLOAT, None) for o in outputs],
        initializer=list(initializers),
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)])
    model.ir_version = 8
    path = folder / f"{nodes[0].op_type}_{opset}.onnx"
    onnx.save(model, str(path))
    expected = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(
        outputs, inputs
    )
    got = OnnxGraph(path)(**{k: torch.from_numpy(v) for k, v in inputs.items()})
    for name, value in zip(outputs, expected, strict=True):
        np.testing.assert_allclose(got[name].numpy(), value, atol=1e-5, err_msg=nodes[0].op_type)


def ints(name: str, values: list[int]):
    return helper.make_tensor(name, TensorProto.INT64, [len(values)], values)


X = np.random.default_rng(0).standard_normal((2, 3, 6, 8)).astype(np.float32)


@pytest.mark.parametrize(
    ("nodes", "extra", "opset"),
    [
        ([helper.make_node("ReduceMean", ["x"], ["y"], axes=[1, 3], keepdims=1)], [], 17),
        ([helper.make_node("ReduceMean", ["x", "a"], ["y"], keepdims=0)], [ints("a", [2])], 18),
        ([helper.make_node("ReduceL2", ["x", "a"], ["y"], keepdims=1)], [ints("a", [-1])], 18),
        ([helper.make_node("ReduceSum", ["x", "a"], ["y"], keepdims=0)], [ints("a", [0, 2])], 17),
        (
            [helper.make_node("Slice", ["x", "s", "e", "a", "t"], ["y"])],
            [ints("s", [1, -1]), ints("e", [100, 0]), ints("a", [3, 2]), ints("t", [2, -2])],
            17,
        ),
        ([helper.make_node("Reshape", ["x", "s"], ["y"])], [ints("s", [0, -1, 4])], 17),
        (
            [helper.make_node("Reshape", ["x", "s"], ["y"], allowzero=1)],
            [ints("s", [2, 3, 48])],
            18,
        ),
        ([helper.make_node("Transpose", ["x"], ["y"], perm=[0, 2, 3, 1])], [], 17),
        ([helper.make_node("Gelu", ["x"], ["y"], approximate="tanh")], [], 20),
        ([helper.make_node("Gelu", ["x"], ["y"])], [], 20),
        ([helper.make_node("Softmax", ["x"], ["y"], axis=2)], [], 17),
        (
            [helper.make_node("LayerNormalization", ["x", "w", "b"], ["y"], axis=-1, epsilon=1e-5)],
            [
                helper.make_tensor("w", TensorProto.FLOAT, [8], np.linspace(0.5, 1.5, 8)),
                helper.make_tensor("b", TensorProto.FLOAT, [8], np.linspace(-1, 1, 8)),
            ],
            17,
        ),
        (
            [
                helper.make_node(
                    "Conv", ["x", "w"], ["y"], strides=[2, 2], pads=[1, 0, 1, 2], group=1
                )
            ],
            [helper.make_tensor("w", TensorProto.FLOAT, [4, 3, 3, 3], np.linspace(-1, 1, 108))],
            17,
        ),
        ([helper.make_node("MaxPool", ["x"], ["y"], kernel_shape=[2, 2], strides=[2, 2])], [], 17),
        ([helper.make_node("GlobalAveragePool", ["x"], ["y"])], [], 17),
        ([helper.make_node("Split", ["x", "s"], ["y", "z"], axis=3)], [ints("s", [3, 5])], 17),
        (
            [
                helper.make_node("Shape", ["x"], ["s"], start=1, end=3),
                helper.make_node("Expand", ["c", "s"], ["y"]),
            ],
            [helper.make_tensor("c", TensorProto.FLOAT, [1, 1], [2.0])],
            17,
        ),
        ([helper.make_node("Gather", ["x", "i"], ["y"], axis=3)], [ints("i", [7, -1, 0])], 17),
        ([helper.make_node("Unsqueeze", ["x", "a"], ["y"])], [ints("a", [0, -1])], 17),
        (
            [helper.make_node("Sigmoid", ["x"], ["s"]), helper.make_node("Mul", ["x", "s"], ["y"])],
            [],
            17,
        ),
    ],
)
def test_operators_match_onnxruntime(tmp_path: Path, nodes, extra, opset) -> None:
    run_both(tmp_path, nodes, {"x": X}, list(nodes[-1].output), opset, extra)


def test_unsupported_ops_are_listed(exported: dict[str, Path]) -> None:
    assert unsupported_ops(onnx.load(str(exported["classic"]))) == []
    assert unsupported_ops(onnx.load(str(exported["dynamo"]))) == []
