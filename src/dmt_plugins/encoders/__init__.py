"""Builtin encoders."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_encoders(register: Register) -> None:
    register("dmt_plugins.encoders.structure:StructureEncoder")
    register("dmt_plugins.encoders.clip_onnx:ClipOnnxEncoder")


@hookimpl
def dmt_register_commands(register: Register) -> None:
    # Through the same hook as any third-party command; imported only when it runs.
    register(
        "dmt_plugins.encoders.commands:encoder",
        name="encoder",
        summary="Prepare encoder files (export-clip: CLIP to clip-onnx).",
    )
