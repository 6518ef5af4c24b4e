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


#: Largest ONNX file dmt parses: protobuf's own limit for one message (bigger models keep
#: their weights in external data files, which this does not count).
MAX_MODEL_BYTES = 2 * 2**30
#: Most graph nodes dmt accepts: CLIP ViT-L/14 has about 5 000, a tracker tens of thousands.
MAX_NODES = 200_000


def parse_model(path: str | Path, what: str) -> tuple[Any, bool]:
    """The model's graph (without external tensors loaded) and whether it has external data,
    after the file's size (before parsing) and its graph's size (before any session)."""
    import onnx

    from dmt_core.data.archive import size_text

    size = Path(path).stat().st_size
    if size > MAX_MODEL_BYTES:
        raise PluginError(
            f"{what} is {size_text(size)}; dmt parses ONNX files of at most "
            f"{size_text(MAX_MODEL_BYTES)} (protobuf's limit: keep larger weights as external data)"
        )
    try:
        model = onnx.load(str(path), load_external_data=False)
    except Exception as error:  # protobuf's DecodeError and friends
        raise PluginError(f"{what} is not an ONNX model: {error}") from None
    nodes = len(model.graph.node)
    if nodes > MAX_NODES:
        raise PluginError(f"{what} has {nodes} graph nodes; dmt accepts at most {MAX_NODES}")
    check_tensor_sizes(model, what)
    return model, check_external_data(model, path, what)


def check_tensor_sizes(model: Any, what: str) -> None:
    """Every tensor stored in the file holds the bytes its dims declare (a forged header could
    make onnxruntime allocate what the file never held)."""
    from onnx import TensorProto

    T = TensorProto
    # Whole-byte element types (packed 4-bit and string tensors are stored otherwise).
    itemsizes = {
        T.FLOAT: 4,
        T.DOUBLE: 8,
        T.FLOAT16: 2,
        T.BFLOAT16: 2,
        T.BOOL: 1,
        T.INT8: 1,
        T.UINT8: 1,
        T.INT16: 2,
        T.UINT16: 2,
        T.INT32: 4,
        T.UINT32: 4,
        T.INT64: 8,
        T.UINT64: 8,
    }
    for tensor in model.graph.initializer:
        itemsize = itemsizes.get(tensor.data_type)
        if tensor.data_location == T.EXTERNAL or not tensor.HasField("raw_data") or not itemsize:
            continue
        count = 1
        for dim in tensor.dims:
            count *= int(dim)
        if count * itemsize != len(tensor.raw_data):
            dims = " x ".join(str(d) for d in tensor.dims) or "scalar"
            raise PluginError(
                f"{what}: tensor {tensor.name!r} declares {dims} but holds "
                f"{len(tensor.raw_data)} bytes: the file is damaged or forged"
            )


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
