"""One way to open an onnxruntime session for every builtin that runs a user's ONNX file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dmt_core.errors import PluginError


def cpu_session(path: str | Path, what: str, threads: int = 0) -> Any:
    """An onnxruntime CPU session for ``path``, with worker-thread spinning off (spinning threads
    doubled the time of alternating onnxruntime and torch calls on this kind of machine).

    Raises:
        PluginError: ``"{what} cannot be loaded: ..."`` when onnxruntime rejects the file.
    """
    import onnxruntime

    settings = onnxruntime.SessionOptions()
    if threads:
        settings.intra_op_num_threads = threads
    settings.add_session_config_entry("session.intra_op.allow_spinning", "0")
    try:
        return onnxruntime.InferenceSession(str(path), settings, providers=["CPUExecutionProvider"])
    except Exception as error:  # onnxruntime raises its own exception types
        raise PluginError(f"{what} cannot be loaded: {error}") from None
