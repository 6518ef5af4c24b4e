"""Builtin maskers."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_maskers(register: Register) -> None:
    register("dmt_plugins.maskers.whole:WholeFrameMasker")
    register("dmt_plugins.maskers.motion:MotionMasker")
    register("dmt_plugins.maskers.onnx_masker:OnnxMasker")
    register("dmt_plugins.maskers.files:FileMasker")
    register("dmt_plugins.maskers.propagate:PropagatingMasker")
    register("dmt_plugins.maskers.select:SelectingMasker")
    register("dmt_plugins.maskers.sam:SamMasker")
    register("dmt_plugins.maskers.background:BackgroundMasker")
    register("dmt_plugins.maskers.auto:AutoMasker")
