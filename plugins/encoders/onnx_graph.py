"""A small differentiable ONNX runner: executes an ONNX graph with torch operations.

Why our own: the sketch side of the semantic loss needs gradients through the user's CLIP
export. onnxruntime gives none; onnx2torch converts only what torch's deprecated classic exporter
writes (not the opset-18+ graphs of the current exporter: Reshape allowzero, ReduceL2-18, Gelu,
...), has had no release since 2024 and imports torchvision, which does not load beside torch
2.13 CPU here. An interpreter over the few dozen operators vision towers use is short, has no
dependency beyond ``onnx`` (to parse the file), and each operator is tested against onnxruntime.

``OnnxGraph(path)`` parses the file, keeps its weights as torch tensors and runs the nodes in
order; ``unsupported_ops(model)`` lists what it cannot run, so a file is refused on load with a
precise message.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from dmt_plugins.onnx_session import parse_model

Op = Callable[[list[Any], dict[str, Any]], list[torch.Tensor]]

_ONNX_TO_TORCH = {
    1: torch.float32,
    2: torch.uint8,
    3: torch.int8,
    5: torch.int16,
    6: torch.int32,
    7: torch.int64,
    9: torch.bool,
    10: torch.float16,
    11: torch.float64,
    16: torch.bfloat16,
}


def _attributes(node: Any) -> dict[str, Any]:
    from onnx import helper, numpy_helper

    values = {}
    for attribute in node.attribute:
        value = helper.get_attribute_value(attribute)
        if attribute.type == attribute.TENSOR:
            value = torch.from_numpy(np.array(numpy_helper.to_array(value)))
        elif isinstance(value, bytes):
            value = value.decode()
        values[attribute.name] = value
    return values


def _ints(value: Any) -> list[int]:
    if isinstance(value, torch.Tensor):
        return [int(v) for v in value.reshape(-1).tolist()]
    return [int(v) for v in value]


def _axes(inputs: list[Any], attrs: dict[str, Any], position: int = 1) -> list[int] | None:
    if len(inputs) > position and inputs[position] is not None:
        return _ints(inputs[position])
    return _ints(attrs["axes"]) if "axes" in attrs else None


def _reduce(function: Callable[..., torch.Tensor]) -> Op:
    def run(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
        x = inputs[0]
        axes = _axes(inputs, attrs)
        keep = bool(attrs.get("keepdims", 1))
        if not axes:
            if attrs.get("noop_with_empty_axes", 0):
                return [x]
            axes = list(range(x.ndim))
        return [function(x, dim=tuple(a % x.ndim for a in axes), keepdim=keep)]

    return run


def _binary(function: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]) -> Op:
    return lambda inputs, attrs: [function(inputs[0], inputs[1])]


def _unary(function: Callable[[torch.Tensor], torch.Tensor]) -> Op:
    return lambda inputs, attrs: [function(inputs[0])]


def _divide(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    if a.is_floating_point() or b.is_floating_point():
        return a / b
    return torch.div(a, b, rounding_mode="trunc")


def _reshape(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x, shape = inputs[0], _ints(inputs[1])
    if not attrs.get("allowzero", 0):
        shape = [x.shape[i] if s == 0 else s for i, s in enumerate(shape)]
    return [x.reshape(shape)]


def _unsqueeze(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x = inputs[0]
    axes = sorted(
        a % (x.ndim + len(_axes(inputs, attrs) or [])) for a in _axes(inputs, attrs) or []
    )
    for axis in axes:
        x = x.unsqueeze(axis)
    return [x]


def _squeeze(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x = inputs[0]
    axes = _axes(inputs, attrs)
    if axes is None:
        return [x.squeeze()]
    for axis in sorted((a % x.ndim for a in axes), reverse=True):
        x = x.squeeze(axis)
    return [x]


def _slice(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x = inputs[0]
    if len(inputs) > 1:
        starts, ends = _ints(inputs[1]), _ints(inputs[2])
        axes = (
            _ints(inputs[3])
            if len(inputs) > 3 and inputs[3] is not None
            else list(range(len(starts)))
        )
        steps = _ints(inputs[4]) if len(inputs) > 4 and inputs[4] is not None else [1] * len(starts)
    else:
        starts, ends = _ints(attrs["starts"]), _ints(attrs["ends"])
        axes = _ints(attrs.get("axes", range(len(starts))))
        steps = [1] * len(starts)
    for start, end, axis, step in zip(starts, ends, axes, steps, strict=True):
        axis %= x.ndim
        size = x.shape[axis]
        if step > 0:
            first = max(0, min(size, start + size if start < 0 else start))
            last = max(0, min(size, end + size if end < 0 else end))
            x = x.narrow(axis, first, max(0, last - first))[
                (slice(None),) * axis + (slice(None, None, step),)
            ]
        else:
            first = max(-1, min(size - 1, start + size if start < 0 else start))
            last = max(-1, min(size - 1, end + size if end < 0 else end))
            index = torch.arange(first, last, step, device=x.device)
            x = x.index_select(axis, index)
    return [x]


def _gather(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x, index = inputs[0], inputs[1].long()
    axis = attrs.get("axis", 0) % x.ndim
    index = torch.where(index < 0, index + x.shape[axis], index)
    picked = x.index_select(axis, index.reshape(-1))
    return [picked.reshape((*x.shape[:axis], *index.shape, *x.shape[axis + 1 :]))]


def _gemm(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    a, b = inputs[0], inputs[1]
    a = a.T if attrs.get("transA", 0) else a
    b = b.T if attrs.get("transB", 0) else b
    out = attrs.get("alpha", 1.0) * (a @ b)
    if len(inputs) > 2 and inputs[2] is not None:
        out = out + attrs.get("beta", 1.0) * inputs[2]
    return [out]


def _pads(attrs: dict[str, Any], dims: int) -> tuple[list[int], bool]:
    if attrs.get("auto_pad", "NOTSET") not in ("NOTSET", "VALID"):
        raise NotImplementedError(f"auto_pad={attrs['auto_pad']}")
    pads = _ints(attrs.get("pads", [0] * 2 * dims))
    return pads, pads[:dims] == pads[dims:]


def _conv(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x, weight = inputs[0], inputs[1]
    bias = inputs[2] if len(inputs) > 2 else None
    dims = weight.ndim - 2
    pads, symmetric = _pads(attrs, dims)
    if not symmetric:
        x = F.pad(x, [p for i in reversed(range(dims)) for p in (pads[i], pads[i + dims])])
        pads = [0] * 2 * dims
    function = {1: F.conv1d, 2: F.conv2d, 3: F.conv3d}[dims]
    return [
        function(
            x,
            weight,
            bias,
            _ints(attrs.get("strides", [1] * dims)),
            pads[:dims],
            _ints(attrs.get("dilations", [1] * dims)),
            attrs.get("group", 1),
        )
    ]


def _pool(kind: str) -> Op:
    def run(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
        x = inputs[0]
        kernel = _ints(attrs["kernel_shape"])
        dims = len(kernel)
        pads, symmetric = _pads(attrs, dims)
        if not symmetric:
            raise NotImplementedError("asymmetric pooling pads")
        strides = _ints(attrs.get("strides", [1] * dims))
        ceil = bool(attrs.get("ceil_mode", 0))
        if kind == "max":
            function = {1: F.max_pool1d, 2: F.max_pool2d, 3: F.max_pool3d}[dims]
            return [
                function(
                    x, kernel, strides, pads[:dims], _ints(attrs.get("dilations", [1] * dims)), ceil
                )
            ]
        function = {1: F.avg_pool1d, 2: F.avg_pool2d, 3: F.avg_pool3d}[dims]
        return [
            function(x, kernel, strides, pads[:dims], ceil, bool(attrs.get("count_include_pad", 0)))
        ]

    return run


def _layer_norm(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x = inputs[0]
    axis = attrs.get("axis", -1) % x.ndim
    shape = x.shape[axis:]
    weight = inputs[1] if len(inputs) > 1 else None
    bias = inputs[2] if len(inputs) > 2 else None
    return [F.layer_norm(x, shape, weight, bias, attrs.get("epsilon", 1e-5))]


def _batch_norm(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x, scale, bias, mean, var = inputs[:5]
    return [F.batch_norm(x, mean, var, scale, bias, False, 0.0, attrs.get("epsilon", 1e-5))]


def _gelu(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    return [F.gelu(inputs[0], approximate=attrs.get("approximate", "none"))]


def _expand(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x = inputs[0]
    shape = torch.broadcast_shapes(tuple(x.shape), tuple(_ints(inputs[1])))
    return [x.expand(shape)]


def _split(inputs: list[Any], attrs: dict[str, Any], outputs: int) -> list[torch.Tensor]:
    x = inputs[0]
    axis = attrs.get("axis", 0) % x.ndim
    sizes = _ints(inputs[1]) if len(inputs) > 1 and inputs[1] is not None else attrs.get("split")
    if sizes is None:
        count = attrs.get("num_outputs", outputs)
        chunk = math.ceil(x.shape[axis] / count)
        sizes = [min(chunk, x.shape[axis] - i * chunk) for i in range(count)]
    return list(torch.split(x, list(sizes), dim=axis))


def _shape(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    shape = list(inputs[0].shape)
    start, end = attrs.get("start", 0), attrs.get("end", len(shape))
    return [torch.tensor(shape[start:end], dtype=torch.int64)]


def _clip(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    low = inputs[1] if len(inputs) > 1 and inputs[1] is not None else attrs.get("min")
    high = inputs[2] if len(inputs) > 2 and inputs[2] is not None else attrs.get("max")
    return [torch.clamp(inputs[0], low, high)]


def _variadic(function: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]) -> Op:
    def run(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
        result = inputs[0]
        for other in inputs[1:]:
            result = function(result, other)
        return [result]

    return run


def _constant(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    if "value" in attrs:
        return [attrs["value"]]
    for key, dtype in (("value_float", torch.float32), ("value_int", torch.int64)):
        if key in attrs:
            return [torch.tensor(attrs[key], dtype=dtype)]
    for key, dtype in (("value_floats", torch.float32), ("value_ints", torch.int64)):
        if key in attrs:
            return [torch.tensor(list(attrs[key]), dtype=dtype)]
    raise NotImplementedError("Constant without a supported value attribute")


OPS: dict[str, Op] = {
    "Abs": _unary(torch.abs),
    "Add": _binary(torch.add),
    "And": _binary(torch.logical_and),
    "AveragePool": _pool("avg"),
    "BatchNormalization": _batch_norm,
    "Cast": lambda i, a: [i[0].to(_ONNX_TO_TORCH[a["to"]])],
    "Clip": _clip,
    "Concat": lambda i, a: [torch.cat(i, dim=a["axis"])],
    "Constant": _constant,
    "ConstantOfShape": lambda i, a: [
        torch.full(
            _ints(i[0]),
            a["value"].reshape(-1)[0].item() if "value" in a else 0.0,
            dtype=a["value"].dtype if "value" in a else torch.float32,
        )
    ],
    "Conv": _conv,
    "Div": _binary(_divide),
    "Equal": _binary(torch.eq),
    "Erf": _unary(torch.erf),
    "Exp": _unary(torch.exp),
    "Expand": _expand,
    "Flatten": lambda i, a: [i[0].reshape(int(np.prod(i[0].shape[: a.get("axis", 1)])), -1)],
    "Gather": _gather,
    "Gelu": _gelu,
    "Gemm": _gemm,
    "GlobalAveragePool": lambda i, a: [i[0].mean(dim=tuple(range(2, i[0].ndim)), keepdim=True)],
    "Greater": _binary(torch.gt),
    "Identity": lambda i, a: [i[0]],
    "LayerNormalization": _layer_norm,
    "Less": _binary(torch.lt),
    "Log": _unary(torch.log),
    "MatMul": _binary(torch.matmul),
    "Max": _variadic(torch.maximum),
    "MaxPool": _pool("max"),
    "Min": _variadic(torch.minimum),
    "Mod": lambda i, a: [
        torch.fmod(i[0], i[1]) if a.get("fmod", 0) else torch.remainder(i[0], i[1])
    ],
    "Mul": _binary(torch.mul),
    "Neg": _unary(torch.neg),
    "Not": _unary(torch.logical_not),
    "Or": _binary(torch.logical_or),
    "Pow": _binary(torch.pow),
    "Range": lambda i, a: [torch.arange(i[0].item(), i[1].item(), i[2].item(), dtype=i[0].dtype)],
    "Reciprocal": _unary(torch.reciprocal),
    "ReduceL2": _reduce(lambda x, dim, keepdim: torch.sqrt((x * x).sum(dim=dim, keepdim=keepdim))),
    "ReduceMax": _reduce(lambda x, dim, keepdim: torch.amax(x, dim=dim, keepdim=keepdim)),
    "ReduceMean": _reduce(torch.mean),
    "ReduceSum": _reduce(torch.sum),
    "Relu": _unary(torch.relu),
    "Reshape": _reshape,
    "Shape": _shape,
    "Sigmoid": _unary(torch.sigmoid),
    "Size": lambda i, a: [torch.tensor(i[0].numel())],
    "Slice": _slice,
    "Softmax": lambda i, a: [torch.softmax(i[0], dim=a.get("axis", -1))],
    "Sqrt": _unary(torch.sqrt),
    "Squeeze": _squeeze,
    "Sub": _binary(torch.sub),
    "Tanh": _unary(torch.tanh),
    "Tile": lambda i, a: [i[0].repeat(_ints(i[1]))],
    "Transpose": lambda i, a: [i[0].permute(a.get("perm", list(range(i[0].ndim))[::-1]))],
    "Unsqueeze": _unsqueeze,
    "Where": lambda i, a: [torch.where(i[0], i[1], i[2])],
}
MULTI_OUTPUT = {"Split": _split}


def unsupported_ops(model: Any) -> list[str]:
    """Operator types of ``model``'s graph this runner cannot execute (sorted, unique)."""
    known = set(OPS) | set(MULTI_OUTPUT)
    return sorted({node.op_type for node in model.graph.node if node.op_type not in known})


class OnnxGraph:
    """Run an ONNX graph as torch code, differentiably.

    Args:
        path: the ``.onnx`` file.

    Raises:
        ValueError: the graph uses operators listed by :func:`unsupported_ops`, or has domains
            other than the default one.
        PluginError: the file is not ONNX, or keeps tensors in files outside its folder.
    """

    def __init__(self, path: str | Path) -> None:
        from onnx import numpy_helper

        # Tensors in other files are read only from beside the model (checked first).
        model, external = parse_model(path, f"ONNX file {str(path)!r}")
        if external:
            from onnx.external_data_helper import load_external_data_for_model

            load_external_data_for_model(model, str(Path(path).resolve().parent))
        missing = unsupported_ops(model)
        if missing:
            raise ValueError(f"operators not supported by dmt's ONNX runner: {', '.join(missing)}")
        self.graph = model.graph
        self.weights = {
            init.name: torch.from_numpy(np.array(numpy_helper.to_array(init)))
            for init in model.graph.initializer
        }
        self.input_names = [i.name for i in model.graph.input if i.name not in self.weights]
        self.output_names = [o.name for o in model.graph.output]
        self.nodes = [(node, _attributes(node)) for node in model.graph.node]

    def to(self, device: torch.device | str) -> OnnxGraph:
        """Move the weights to ``device`` (returns self)."""
        self.weights = {name: value.to(device) for name, value in self.weights.items()}
        return self

    def __call__(self, **inputs: torch.Tensor) -> dict[str, torch.Tensor]:
        values: dict[str, Any] = dict(self.weights)
        values.update(inputs)
        device = next(iter(inputs.values())).device if inputs else torch.device("cpu")
        for node, attrs in self.nodes:
            args = [values[name] if name else None for name in node.input]
            if node.op_type in MULTI_OUTPUT:
                results = MULTI_OUTPUT[node.op_type](args, attrs, len(node.output))
            else:
                results = OPS[node.op_type](args, attrs)
            for name, value in zip(node.output, results, strict=False):
                if (
                    isinstance(value, torch.Tensor)
                    and value.device != device
                    and not value.is_floating_point()
                ):
                    value = value.to(device)
                values[name] = value
        return {name: values[name] for name in self.output_names}
