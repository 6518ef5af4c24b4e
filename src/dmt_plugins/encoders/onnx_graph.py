"""A small differentiable ONNX runner: executes an ONNX graph with torch operations.

Why our own: the sketch side of the semantic loss needs gradients through the user's CLIP
export. onnxruntime gives none; onnx2torch converts only what torch's deprecated classic exporter
writes (not the opset-18+ graphs of the current exporter: Reshape allowzero, ReduceL2-18, Gelu,
...), has had no release since 2024 and imports torchvision, which does not load beside torch
2.13 CPU here. An interpreter over the few dozen operators vision towers use is short and has no
dependency beyond ``onnx`` (to parse the file).

What it runs is stated in :data:`~dmt_plugins.encoders.onnx_operators.OPERATORS`: per
operator, the ONNX operator versions it implements. A model's opset picks each node's version;
a node of another domain, an unknown operator or a version not in the table is refused on load,
naming operator, version and opset (:func:`unsupported_ops`).

``OnnxGraph(path)`` parses the file, keeps its weights as torch tensors and runs the nodes in
order, each with the implementation of its version.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dmt_plugins.encoders.onnx_operators import MULTI_OUTPUT, OPERATORS
from dmt_plugins.onnx_session import parse_model


def _attributes(node: Any) -> dict[str, Any]:
    """A node's attributes by name: tensors as torch tensors, strings decoded."""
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


#: The operator domains the runner implements (the default ONNX domain, by either name).
DEFAULT_DOMAINS = ("", "ai.onnx")


def default_opset(model: Any) -> int:
    """The model's opset of the default domain.

    Raises:
        ValueError: the model imports other operator sets, or none of the default domain.
    """
    versions = {entry.domain: entry.version for entry in model.opset_import}
    others = sorted(d for d in versions if d not in DEFAULT_DOMAINS)
    if others:
        raise ValueError(
            f"the model imports operator domains {', '.join(others)}; dmt's runner implements "
            "the default ONNX domain only"
        )
    found = [versions[d] for d in DEFAULT_DOMAINS if d in versions]
    if not found:
        raise ValueError("the model declares no opset of the default ONNX domain")
    return int(max(found))


def operator_version(op_type: str, opset: int) -> int | None:
    """The version of ``op_type`` that opset ``opset`` selects (None: no such operator)."""
    from onnx import defs

    try:
        return int(defs.get_schema(op_type, opset, "").since_version)
    except defs.SchemaError:
        return None


def unsupported_ops(model: Any) -> list[str]:
    """What of ``model``'s graph this runner cannot execute, one entry per distinct problem:
    an unknown operator (``"Foo"``), an operator version it does not implement (``"Softmax-11
    (opset 12)"``) or a node of another domain (``"com.microsoft:FusedGemm"``); sorted.

    Raises:
        ValueError: as :func:`default_opset`.
    """
    opset = default_opset(model)
    problems = set()
    for node in model.graph.node:
        if node.domain not in DEFAULT_DOMAINS:
            problems.add(f"{node.domain}:{node.op_type}")
            continue
        table = OPERATORS.get(node.op_type) or MULTI_OUTPUT.get(node.op_type)
        version = operator_version(node.op_type, opset)
        if table is None or version is None:
            problems.add(node.op_type)
        elif version not in table:
            implemented = ", ".join(str(v) for v in sorted(table))
            problems.add(
                f"{node.op_type}-{version} (opset {opset}; implemented versions {implemented})"
            )
    return sorted(problems)


class OnnxGraph:
    """Run an ONNX graph as torch code, differentiably.

    Args:
        path: the ``.onnx`` file.

    Raises:
        ValueError: the graph uses operators, operator versions or domains listed by
            :func:`unsupported_ops`, or defines local functions.
        PluginError: the file is not ONNX, or keeps tensors in files outside its folder.
    """

    def __init__(self, path: str | Path) -> None:
        from onnx import numpy_helper

        # Tensors in other files are read only from beside the model (checked first).
        model, external = parse_model(path, f"ONNX file {str(path)!r}")
        if external:
            from onnx.external_data_helper import load_external_data_for_model

            load_external_data_for_model(model, str(Path(path).resolve().parent))
        if len(model.functions):
            raise ValueError("the model defines local functions; dmt's runner runs plain graphs")
        missing = unsupported_ops(model)
        if missing:
            raise ValueError(f"operators not supported by dmt's ONNX runner: {', '.join(missing)}")
        self.opset = default_opset(model)
        self.graph = model.graph
        self.weights = {
            init.name: torch.from_numpy(np.array(numpy_helper.to_array(init)))
            for init in model.graph.initializer
        }
        self.input_names = [i.name for i in model.graph.input if i.name not in self.weights]
        self.output_names = [o.name for o in model.graph.output]
        self.nodes = [
            (node, _attributes(node), self._implementation(node)) for node in model.graph.node
        ]

    def _implementation(self, node: Any) -> Callable[..., list[torch.Tensor]]:
        version = operator_version(node.op_type, self.opset)
        assert version is not None  # unsupported_ops has refused anything else
        if node.op_type in MULTI_OUTPUT:
            multi = MULTI_OUTPUT[node.op_type][version]
            count = len(node.output)
            return lambda inputs, attrs: multi(inputs, attrs, count)
        return OPERATORS[node.op_type][version]

    def to(self, device: torch.device | str) -> OnnxGraph:
        """Move the weights to ``device`` (returns self)."""
        self.weights = {name: value.to(device) for name, value in self.weights.items()}
        return self

    def __call__(self, **inputs: torch.Tensor) -> dict[str, torch.Tensor]:
        values: dict[str, Any] = dict(self.weights)
        values.update(inputs)
        device = next(iter(inputs.values())).device if inputs else torch.device("cpu")
        for node, attrs, implementation in self.nodes:
            args = [values[name] if name else None for name in node.input]
            results = implementation(args, attrs)
            for name, value in zip(node.output, results, strict=False):
                if (
                    isinstance(value, torch.Tensor)
                    and value.device != device
                    and not value.is_floating_point()
                ):
                    value = value.to(device)
                values[name] = value
        return {name: values[name] for name in self.output_names}
