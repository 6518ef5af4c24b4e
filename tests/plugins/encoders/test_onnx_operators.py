"""Every (operator, version) of the ONNX runner's table against onnxruntime, generated: one
test per entry, at the opset that selects that version; plus the domain and opset checks."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
from onnx import TensorProto, helper

from dmt_plugins.encoders.onnx_graph import OnnxGraph, operator_version, unsupported_ops
from dmt_plugins.encoders.onnx_operators import MULTI_OUTPUT, OPERATORS

RNG = np.random.default_rng(0)
X = RNG.standard_normal((2, 3, 6, 8)).astype(np.float32)
#: A case: (nodes, initializers, outputs), the graph's input is always ``x`` = X.
Case = tuple[list, list, list[str]]


def node(op: str, inputs: list[str], outputs: list[str], **attrs) -> onnx.NodeProto:
    return helper.make_node(op, inputs, outputs, **attrs)


def ints(name: str, values: list[int]) -> onnx.TensorProto:
    return helper.make_tensor(name, TensorProto.INT64, [len(values)], values)


def floats(name: str, shape: list[int], values) -> onnx.TensorProto:
    data = np.asarray(values, np.float32).reshape(-1)
    return helper.make_tensor(name, TensorProto.FLOAT, shape, data)


def scalar(name: str, value: float) -> onnx.TensorProto:
    return helper.make_tensor(name, TensorProto.FLOAT, [], [value])


def to_float(name: str, out: str = "y") -> onnx.NodeProto:
    return node("Cast", [name], [out], to=TensorProto.FLOAT)


def unary(op: str, positive: bool = False) -> Callable[[int], Case]:
    def case(opset: int) -> Case:
        if positive:
            return [node("Abs", ["x"], ["a"]), node(op, ["a"], ["y"])], [], ["y"]
        return [node(op, ["x"], ["y"])], [], ["y"]

    return case


def binary(op: str) -> Callable[[int], Case]:
    return lambda opset: (
        [node(op, ["x", "w"], ["y"])],
        [floats("w", [8], np.linspace(1, 2, 8))],
        ["y"],
    )


def compare(op: str) -> Callable[[int], Case]:
    return lambda opset: (
        [node(op, ["x", "w"], ["b"]), to_float("b")],
        [floats("w", [8], np.linspace(-1, 1, 8))],
        ["y"],
    )


def logical(op: str) -> Callable[[int], Case]:
    def case(opset: int) -> Case:
        nodes = [
            node("Greater", ["x", "zero"], ["p"]),
            node("Less", ["x", "one"], ["q"]),
            node(op, ["p", "q"], ["b"]),
            to_float("b"),
        ]
        return nodes, [scalar("zero", 0.0), scalar("one", 1.0)], ["y"]

    return case


def reduce(op: str, input_axes_from: int) -> Callable[[int], Case]:
    def case(opset: int) -> Case:
        if opset >= input_axes_from:
            return [node(op, ["x", "a"], ["y"], keepdims=0)], [ints("a", [1, -1])], ["y"]
        return [node(op, ["x"], ["y"], axes=[1, -1], keepdims=1)], [], ["y"]

    return case


def squeeze(op: str) -> Callable[[int], Case]:
    def case(opset: int) -> Case:
        first = (
            node("Unsqueeze", ["x", "u"], ["e"])
            if opset >= 13
            else node("Unsqueeze", ["x"], ["e"], axes=[1])
        )
        if op == "Unsqueeze":
            return [first], [ints("u", [1])] if opset >= 13 else [], ["e"]
        second = (
            node("Squeeze", ["e", "u"], ["y"])
            if opset >= 13
            else node("Squeeze", ["e"], ["y"], axes=[1])
        )
        return [first, second], [ints("u", [1])] if opset >= 13 else [], ["y"]

    return case


def split(opset: int) -> Case:
    if opset >= 13:
        return [node("Split", ["x", "s"], ["y", "z"], axis=3)], [ints("s", [3, 5])], ["y", "z"]
    return [node("Split", ["x"], ["y", "z"], axis=3, split=[3, 5])], [], ["y", "z"]


def clip(opset: int) -> Case:
    return [node("Clip", ["x", "lo", "hi"], ["y"])], [scalar("lo", -0.5), scalar("hi", 0.7)], ["y"]


def slice_(opset: int) -> Case:
    extra = [ints("s", [1, -1]), ints("e", [100, 0]), ints("a", [3, 2]), ints("t", [2, -2])]
    return [node("Slice", ["x", "s", "e", "a", "t"], ["y"])], extra, ["y"]


def softmax(opset: int) -> Case:
    # axis 1 on a 4-D input: opsets 1-12 normalise over dims 1..3 together, 13 over dim 1 only.
    return [node("Softmax", ["x"], ["y"], axis=1)], [], ["y"]


def cast(opset: int) -> Case:
    return [node("Cast", ["x"], ["i"], to=TensorProto.INT32), to_float("i")], [], ["y"]


def constant(opset: int) -> Case:
    value = helper.make_tensor("v", TensorProto.FLOAT, [8], np.linspace(0, 1, 8))
    return [node("Constant", [], ["c"], value=value), node("Add", ["x", "c"], ["y"])], [], ["y"]


def constant_of_shape(opset: int) -> Case:
    value = helper.make_tensor("v", TensorProto.FLOAT, [1], [2.5])
    nodes = [
        node("Shape", ["x"], ["s"]),
        node("ConstantOfShape", ["s"], ["c"], value=value),
        node("Add", ["x", "c"], ["y"]),
    ]
    return nodes, [], ["y"]


def conv(opset: int) -> Case:
    weight = floats("w", [4, 3, 3, 3], np.linspace(-1, 1, 108))
    return (
        [node("Conv", ["x", "w", "b"], ["y"], strides=[2, 2], pads=[1, 0, 1, 2])],
        [weight, floats("b", [4], [0.1, -0.2, 0.3, 0.0])],
        ["y"],
    )


def pool(op: str) -> Callable[[int], Case]:
    def case(opset: int) -> Case:
        attrs = {"kernel_shape": [3, 3], "strides": [2, 2], "pads": [1, 1, 1, 1]}
        if op == "AveragePool":
            attrs["count_include_pad"] = 1
        return [node(op, ["x"], ["y"], **attrs)], [], ["y"]

    return case


def batch_norm(opset: int) -> Case:
    extra = [
        floats("s", [3], [1.0, 0.5, 2.0]),
        floats("b", [3], [0.0, 0.1, -0.1]),
        floats("m", [3], [0.2, -0.1, 0.0]),
        floats("v", [3], [1.0, 0.5, 2.0]),
    ]
    return (
        [node("BatchNormalization", ["x", "s", "b", "m", "v"], ["y"], epsilon=1e-3)],
        extra,
        ["y"],
    )


def layer_norm(opset: int) -> Case:
    extra = [floats("w", [8], np.linspace(0.5, 1.5, 8)), floats("b", [8], np.linspace(-1, 1, 8))]
    return [node("LayerNormalization", ["x", "w", "b"], ["y"], axis=-1, epsilon=1e-5)], extra, ["y"]


def gemm(opset: int) -> Case:
    nodes = [
        node("Reshape", ["x", "shape"], ["m"]),
        node("Gemm", ["m", "w", "c"], ["y"], transB=1, alpha=0.5, beta=2.0),
    ]
    extra = [
        ints("shape", [36, 8]),
        floats("w", [4, 8], np.linspace(-1, 1, 32)),
        floats("c", [4], [1.0, 2.0, 3.0, 4.0]),
    ]
    return nodes, extra, ["y"]


def gather(opset: int) -> Case:
    return [node("Gather", ["x", "i"], ["y"], axis=3)], [ints("i", [7, -1, 0])], ["y"]


def expand(opset: int) -> Case:
    nodes = [
        node("Shape", ["x"], ["s"], start=1, end=3) if opset >= 15 else node("Shape", ["x"], ["s"]),
        node("Expand", ["c", "s"], ["y"]),
    ]
    return nodes, [floats("c", [1, 1], [2.0])], ["y"]


def shape(opset: int) -> Case:
    attrs = {"start": 1, "end": -1} if opset >= 15 else {}
    return [node("Shape", ["x"], ["s"], **attrs), to_float("s")], [], ["y"]


def size(opset: int) -> Case:
    return [node("Size", ["x"], ["s"]), to_float("s")], [], ["y"]


def flatten(opset: int) -> Case:
    return [node("Flatten", ["x"], ["y"], axis=2)], [], ["y"]


def gelu(opset: int) -> Case:
    return (
        [
            node("Gelu", ["x"], ["a"], approximate="tanh"),
            node("Gelu", ["x"], ["b"]),
            node("Add", ["a", "b"], ["y"]),
        ],
        [],
        ["y"],
    )


def variadic(op: str) -> Callable[[int], Case]:
    return lambda opset: (
        [node(op, ["x", "zero", "w"], ["y"])],
        [scalar("zero", 0.0), floats("w", [8], np.linspace(-1, 1, 8))],
        ["y"],
    )


def mod(opset: int) -> Case:
    nodes = [
        node("Mul", ["x", "ten"], ["t"]),
        node("Cast", ["t"], ["i"], to=TensorProto.INT64),
        node("Mod", ["i", "three"], ["r"]),
        to_float("r"),
    ]
    return nodes, [scalar("ten", 10.0), ints("three", [3])], ["y"]


def power(opset: int) -> Case:
    return [node("Abs", ["x"], ["a"]), node("Pow", ["a", "p"], ["y"])], [scalar("p", 1.5)], ["y"]


def arange(opset: int) -> Case:
    nodes = [node("Range", ["a", "b", "c"], ["r"]), node("Add", ["x", "r"], ["y"])]
    return nodes, [scalar("a", 0.0), scalar("b", 12.0), scalar("c", 1.5)], ["y"]


def reshape(opset: int) -> Case:
    if opset >= 14:
        return [node("Reshape", ["x", "s"], ["y"], allowzero=0)], [ints("s", [0, -1, 4])], ["y"]
    return [node("Reshape", ["x", "s"], ["y"])], [ints("s", [0, -1, 4])], ["y"]


def transpose(opset: int) -> Case:
    return [node("Transpose", ["x"], ["y"], perm=[0, 2, 3, 1])], [], ["y"]


def tile(opset: int) -> Case:
    return [node("Tile", ["x", "r"], ["y"])], [ints("r", [1, 2, 1, 3])], ["y"]


def where(opset: int) -> Case:
    nodes = [
        node("Greater", ["x", "zero"], ["c"]),
        node("Neg", ["x"], ["n"]),
        node("Where", ["c", "x", "n"], ["y"]),
    ]
    return nodes, [scalar("zero", 0.0)], ["y"]


def concat(opset: int) -> Case:
    return [node("Concat", ["x", "x"], ["y"], axis=1)], [], ["y"]


def matmul(opset: int) -> Case:
    return [node("MatMul", ["x", "w"], ["y"])], [floats("w", [8, 4], np.linspace(-1, 1, 32))], ["y"]


def equal(opset: int) -> Case:
    nodes = [
        node("Greater", ["x", "zero"], ["g"]),
        node("Cast", ["g"], ["i"], to=TensorProto.INT64),
        node("Equal", ["i", "one"], ["b"]),
        to_float("b"),
    ]
    return nodes, [scalar("zero", 0.0), ints("one", [1])], ["y"]


def not_(opset: int) -> Case:
    nodes = [node("Greater", ["x", "zero"], ["g"]), node("Not", ["g"], ["b"]), to_float("b")]
    return nodes, [scalar("zero", 0.0)], ["y"]


CASES: dict[str, Callable[[int], Case]] = {
    "Abs": unary("Abs"),
    "Add": binary("Add"),
    "And": logical("And"),
    "AveragePool": pool("AveragePool"),
    "BatchNormalization": batch_norm,
    "Cast": cast,
    "Clip": clip,
    "Concat": concat,
    "Constant": constant,
    "ConstantOfShape": constant_of_shape,
    "Conv": conv,
    "Div": binary("Div"),
    "Equal": equal,
    "Erf": unary("Erf"),
    "Exp": unary("Exp"),
    "Expand": expand,
    "Flatten": flatten,
    "Gather": gather,
    "Gelu": gelu,
    "Gemm": gemm,
    "GlobalAveragePool": unary("GlobalAveragePool"),
    "Greater": compare("Greater"),
    "Identity": unary("Identity"),
    "LayerNormalization": layer_norm,
    "Less": compare("Less"),
    "Log": unary("Log", positive=True),
    "MatMul": matmul,
    "Max": variadic("Max"),
    "MaxPool": pool("MaxPool"),
    "Min": variadic("Min"),
    "Mod": mod,
    "Mul": binary("Mul"),
    "Neg": unary("Neg"),
    "Not": not_,
    "Or": logical("Or"),
    "Pow": power,
    "Range": arange,
    "Reciprocal": unary("Reciprocal"),
    "ReduceL2": reduce("ReduceL2", 18),
    "ReduceMax": reduce("ReduceMax", 18),
    "ReduceMean": reduce("ReduceMean", 18),
    "ReduceSum": reduce("ReduceSum", 13),
    "Relu": unary("Relu"),
    "Reshape": reshape,
    "Shape": shape,
    "Sigmoid": unary("Sigmoid"),
    "Size": size,
    "Slice": slice_,
    "Softmax": softmax,
    "Split": split,
    "Sqrt": unary("Sqrt", positive=True),
    "Squeeze": squeeze("Squeeze"),
    "Sub": binary("Sub"),
    "Tanh": unary("Tanh"),
    "Tile": tile,
    "Transpose": transpose,
    "Unsqueeze": squeeze("Unsqueeze"),
    "Where": where,
}

ENTRIES = sorted(
    (op, version)
    for table in (OPERATORS, MULTI_OUTPUT)
    for op, versions in table.items()
    for version in versions
)


def test_every_operator_has_a_case() -> None:
    missing = sorted({op for op, _ in ENTRIES} - set(CASES))
    assert not missing, f"add a case for {missing}"


def build(case: Case, opset: int, folder: Path, label: str) -> Path:
    nodes, initializers, outputs = case
    graph = helper.make_graph(
        nodes,
        "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, X.shape)],
        [helper.make_tensor_value_info(o, TensorProto.FLOAT, None) for o in outputs],
        initializer=initializers,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)])
    model.ir_version = 10
    path = folder / f"{label}.onnx"
    onnx.save(model, str(path))
    return path


@pytest.mark.parametrize(("op", "version"), ENTRIES, ids=[f"{o}-{v}" for o, v in ENTRIES])
def test_operator_version_matches_onnxruntime(tmp_path: Path, op: str, version: int) -> None:
    # The opset equal to the version selects exactly that version of the operator; opset 7 where
    # it still does, so that the cases' helper nodes (Cast-6 and later) exist.
    opset = 7 if version < 7 and operator_version(op, 7) == version else version
    assert operator_version(op, opset) == version
    nodes, initializers, outputs = CASES[op](opset)
    assert op in {n.op_type for n in nodes}
    path = build((nodes, initializers, outputs), opset, tmp_path, f"{op}-{version}")
    expected = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(
        outputs, {"x": X}
    )
    got = OnnxGraph(path)(x=torch.from_numpy(X))
    for name, value in zip(outputs, expected, strict=True):
        np.testing.assert_allclose(
            got[name].numpy(), value, atol=1e-5, rtol=1e-5, err_msg=f"{op}-{version}"
        )


def test_a_version_it_does_not_implement_is_refused(tmp_path: Path) -> None:
    # Reshape-1 took the shape as an attribute: opset 4 selects it.
    model = build(([node("Reshape", ["x"], ["y"], shape=[2, -1])], [], ["y"]), 4, tmp_path, "old")
    problems = unsupported_ops(onnx.load(str(model)))
    assert problems == ["Reshape-1 (opset 4; implemented versions 5, 13, 14, 19, 21, 23, 24, 25)"]
    with pytest.raises(ValueError, match="Reshape-1 \\(opset 4"):
        OnnxGraph(model)


def test_softmax_follows_its_opset(tmp_path: Path) -> None:
    """The same node means different things at opset 12 and 13; each is run as it means."""
    results = {}
    for opset in (12, 13):
        path = build(softmax(opset), opset, tmp_path, f"softmax-{opset}")
        results[opset] = OnnxGraph(path)(x=torch.from_numpy(X))["y"]
    assert not torch.allclose(results[12], results[13])
    torch.testing.assert_close(results[12].sum(dim=(1, 2, 3)), torch.ones(2))
    torch.testing.assert_close(results[13].sum(dim=1), torch.ones(2, 6, 8))


def test_other_domains_are_refused(tmp_path: Path) -> None:
    nodes = [helper.make_node("FusedGemm", ["x", "x"], ["y"], domain="com.microsoft")]
    graph = helper.make_graph(
        nodes,
        "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, X.shape)],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, None)],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    assert unsupported_ops(model) == ["com.microsoft:FusedGemm"]
    model.opset_import.append(helper.make_opsetid("com.microsoft", 1))
    with pytest.raises(ValueError, match=r"imports operator domains com\.microsoft"):
        unsupported_ops(model)
