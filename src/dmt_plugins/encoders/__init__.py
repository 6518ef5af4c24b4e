"""Builtin encoders."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_encoders(register: Register) -> None:
    register(
        "dmt_plugins.encoders.structure:StructureEncoder",
        name="kornia",
        summary="offline structure encoder: multi-scale oriented edge energy (kornia), no weights",
    )
    register(
        "dmt_plugins.encoders.clip_onnx:ClipOnnxEncoder",
        name="clip-onnx",
        summary="CLIP visual tower from a user's ONNX file, differentiable (torch) and fast (ORT)",
    )


@hookimpl
def dmt_register_commands(register: Register) -> None:
    # Through the same hook as any third-party command; imported only when it runs.
    register(
        "dmt_plugins.encoders.commands:encoder",
        name="encoder",
        summary="Prepare encoder files (export-clip: CLIP to clip-onnx).",
    )
