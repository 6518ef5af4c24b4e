"""The operators :mod:`~dmt_plugins.encoders.onnx_graph` runs, as torch operations: per
operator, the ONNX operator versions it implements (:data:`OPERATORS`; an operator's meaning
can change between opsets: Softmax-11 normalises over all trailing dimensions, Softmax-13 over
one). Every (operator, version) entry is tested against onnxruntime
(tests/plugins/encoders/test_onnx_operators.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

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
            function: Any = {1: F.max_pool1d, 2: F.max_pool2d, 3: F.max_pool3d}[dims]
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


def _softmax(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    """Softmax-13: along ``axis`` (default -1)."""
    return [torch.softmax(inputs[0], dim=attrs.get("axis", -1))]


def _softmax_2d(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    """Softmax-1/11: the input seen as 2-D, [dims before axis] x [axis and after] (default
    axis 1), normalised over the second part as a whole."""
    x = inputs[0]
    axis = attrs.get("axis", 1) % max(1, x.ndim)
    flat = x.reshape(int(np.prod(x.shape[:axis])), -1)
    return [torch.softmax(flat, dim=1).reshape(x.shape)]


def _versions(run: Op, versions: tuple[int, ...]) -> dict[int, Op]:
    return dict.fromkeys(versions, run)


def _cast(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    return [inputs[0].to(_ONNX_TO_TORCH[attrs["to"]])]


def _constant_of_shape(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    value = attrs.get("value")
    fill = value.reshape(-1)[0].item() if value is not None else 0.0
    dtype = value.dtype if value is not None else torch.float32
    return [torch.full(_ints(inputs[0]), fill, dtype=dtype)]


def _flatten(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x = inputs[0]
    return [x.reshape(int(np.prod(x.shape[: attrs.get("axis", 1)])), -1)]


def _global_average_pool(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x = inputs[0]
    return [x.mean(dim=tuple(range(2, x.ndim)), keepdim=True)]


def _mod(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    a, b = inputs[0], inputs[1]
    return [torch.fmod(a, b) if attrs.get("fmod", 0) else torch.remainder(a, b)]


def _range(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    start, limit, delta = (v.item() for v in inputs[:3])
    return [torch.arange(start, limit, delta, dtype=inputs[0].dtype)]


def _l2(x: torch.Tensor, dim: tuple[int, ...], keepdim: bool) -> torch.Tensor:
    return torch.sqrt((x * x).sum(dim=dim, keepdim=keepdim))


def _amax(x: torch.Tensor, dim: tuple[int, ...], keepdim: bool) -> torch.Tensor:
    return torch.amax(x, dim=dim, keepdim=keepdim)


def _transpose(inputs: list[Any], attrs: dict[str, Any]) -> list[torch.Tensor]:
    x = inputs[0]
    return [x.permute(attrs.get("perm", list(range(x.ndim))[::-1]))]


#: Operator -> {ONNX operator version (the schema's ``since_version``) -> implementation}. A
#: node runs only if the version its model's opset selects is listed here: a version whose
#: meaning differs from the implemented ones (or one newer than this table) is refused on load.
#: Every (operator, version) pair is tested against onnxruntime
#: (tests/plugins/encoders/test_onnx_operators.py).
OPERATORS: dict[str, dict[int, Op]] = {
    "Abs": _versions(_unary(torch.abs), (6, 13)),
    "Add": _versions(_binary(torch.add), (7, 13, 14)),
    "And": _versions(_binary(torch.logical_and), (7,)),
    "AveragePool": _versions(_pool("avg"), (11, 19, 22)),
    "BatchNormalization": _versions(_batch_norm, (9, 14, 15)),
    "Cast": _versions(_cast, (6, 9, 13, 19, 21, 23, 24, 25)),
    "Clip": _versions(_clip, (11, 12, 13)),
    "Concat": _versions(lambda i, a: [torch.cat(i, dim=a["axis"])], (4, 11, 13)),
    "Constant": _versions(_constant, (11, 12, 13, 19, 21, 23, 24, 25)),
    "ConstantOfShape": _versions(_constant_of_shape, (9, 20, 21, 23, 24, 25)),
    "Conv": _versions(_conv, (1, 11, 22)),
    "Div": _versions(_binary(_divide), (7, 13, 14)),
    "Equal": _versions(_binary(torch.eq), (7, 11, 13, 19)),
    "Erf": _versions(_unary(torch.erf), (9, 13)),
    "Exp": _versions(_unary(torch.exp), (6, 13)),
    "Expand": _versions(_expand, (8, 13)),
    "Flatten": _versions(_flatten, (9, 11, 13, 21, 23, 24, 25)),
    "Gather": _versions(_gather, (11, 13)),
    "Gelu": _versions(_gelu, (20,)),
    "Gemm": _versions(_gemm, (9, 11, 13)),
    "GlobalAveragePool": _versions(_global_average_pool, (1, 22)),
    "Greater": _versions(_binary(torch.gt), (7, 9, 13)),
    "Identity": _versions(lambda i, a: [i[0]], (1, 13, 14, 16, 19, 21, 23, 24, 25)),
    "LayerNormalization": _versions(_layer_norm, (17,)),
    "Less": _versions(_binary(torch.lt), (7, 9, 13)),
    "Log": _versions(_unary(torch.log), (6, 13)),
    "MatMul": _versions(_binary(torch.matmul), (9, 13)),
    "Max": _versions(_variadic(torch.maximum), (8, 12, 13)),
    "MaxPool": _versions(_pool("max"), (10, 11, 12, 22)),
    "Min": _versions(_variadic(torch.minimum), (8, 12, 13)),
    "Mod": _versions(_mod, (10, 13)),
    "Mul": _versions(_binary(torch.mul), (7, 13, 14)),
    "Neg": _versions(_unary(torch.neg), (6, 13)),
    "Not": _versions(_unary(torch.logical_not), (1,)),
    "Or": _versions(_binary(torch.logical_or), (7,)),
    "Pow": _versions(_binary(torch.pow), (12, 13, 15)),
    "Range": _versions(_range, (11,)),
    "Reciprocal": _versions(_unary(torch.reciprocal), (6, 13)),
    "ReduceL2": _versions(_reduce(_l2), (11, 13, 18)),
    "ReduceMax": _versions(_reduce(_amax), (11, 12, 13, 18, 20)),
    "ReduceMean": _versions(_reduce(torch.mean), (11, 13, 18)),
    "ReduceSum": _versions(_reduce(torch.sum), (11, 13)),
    "Relu": _versions(_unary(torch.relu), (6, 13, 14)),
    "Reshape": _versions(_reshape, (5, 13, 14, 19, 21, 23, 24, 25)),
    "Shape": _versions(_shape, (1, 13, 15, 19, 21, 23, 24, 25)),
    "Sigmoid": _versions(_unary(torch.sigmoid), (6, 13)),
    "Size": _versions(lambda i, a: [torch.tensor(i[0].numel())], (1, 13, 19, 21, 23, 24, 25)),
    "Slice": _versions(_slice, (10, 11, 13)),
    "Softmax": {1: _softmax_2d, 11: _softmax_2d, 13: _softmax},
    "Sqrt": _versions(_unary(torch.sqrt), (6, 13)),
    "Squeeze": _versions(_squeeze, (11, 13, 21, 23, 24, 25)),
    "Sub": _versions(_binary(torch.sub), (7, 13, 14)),
    "Tanh": _versions(_unary(torch.tanh), (6, 13)),
    "Tile": _versions(lambda i, a: [i[0].repeat(_ints(i[1]))], (6, 13)),
    "Transpose": _versions(_transpose, (1, 13, 21, 23, 24, 25)),
    "Unsqueeze": _versions(_unsqueeze, (11, 13, 21, 23, 24, 25)),
    "Where": _versions(lambda i, a: [torch.where(i[0], i[1], i[2])], (9, 16)),
}
#: Operators with several outputs: implementations also receive the node's output count.
MULTI_OUTPUT: dict[str, dict[int, Callable[..., list[torch.Tensor]]]] = {
    "Split": dict.fromkeys((11, 13, 18), _split),
}
