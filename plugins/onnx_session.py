"""One way to open an onnxruntime session for every builtin that runs a user's ONNX file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dmt_core.errors import PluginError


def check_external_data(model: Any, path: str | Path, what: str) -> bool:
    """Whether the model keeps tensors in other files ("external data", as torch's dynamo
    exporter writes by default), after checking that every such file is a plain name in the
    model's own folder: a stranger's model must not make dmt read any other file."""
    from onnx import TensorProto

    tensors = list(model.graph.initializer)
    for node in model.graph.node:
        tensors.extend(a.t for a in node.attribute if a.HasField("t"))
    folder = Path(path).resolve().parent
    external = False
    for tensor in tensors:
        if tensor.data_location != TensorProto.EXTERNAL:
            continue
        external = True
        location = next((e.value for e in tensor.external_data if e.key == "location"), "")
        target = (folder / location).resolve()
        if not location or Path(location).is_absolute() or target.parent != folder:
            raise PluginError(
                f"{what} keeps tensor {tensor.name!r} in {location!r}, outside its own folder; "
                "dmt reads external data only from files beside the model"
            )
        if not target.is_file():
            raise PluginError(
                f"{what} keeps tensor {tensor.name!r} in {location!r}, which is missing; copy "
                "it next to the model"
            )
    return external


def parse_model(path: str | Path, what: str) -> tuple[Any, bool]:
    """The model's graph (without external tensors loaded) and whether it has external data."""
    import onnx

    try:
        model = onnx.load(str(path), load_external_data=False)
    except Exception as error:  # protobuf's DecodeError and friends
        raise PluginError(f"{what} is not an ONNX model: {error}") from None
    return model, check_external_data(model, path, what)


def cpu_session(path: str | Path, what: str, threads: int = 0) -> Any:
    """An onnxruntime CPU session for ``path``, with worker-thread spinning off (spinning threads
    doubled the time of alternating onnxruntime and torch calls on this kind of machine).

    The file is parsed and its external data checked (:func:`check_external_data`) before
    onnxruntime sees it; a self-contained file is handed over as bytes, so onnxruntime has no
    folder to open anything in.

    Raises:
        PluginError: ``"{what} cannot be loaded: ..."`` when onnxruntime rejects the file.
    """
    import onnxruntime

    settings = onnxruntime.SessionOptions()
    if threads:
        settings.intra_op_num_threads = threads
    settings.add_session_config_entry("session.intra_op.allow_spinning", "0")
    _, external = parse_model(path, what)
    source = str(path) if external else Path(path).read_bytes()
    try:
        return onnxruntime.InferenceSession(source, settings, providers=["CPUExecutionProvider"])
    except Exception as error:  # onnxruntime raises its own exception types
        raise PluginError(f"{what} cannot be loaded: {error}") from None
