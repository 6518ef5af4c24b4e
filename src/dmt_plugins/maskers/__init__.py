"""Builtin maskers."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_maskers(register: Register) -> None:
    register(
        "dmt_plugins.maskers.whole:WholeFrameMasker",
        name="none",
        summary="no object mask: the whole frame is the object",
    )
    register(
        "dmt_plugins.maskers.motion:MotionMasker",
        name="tracks",
        summary="object masks from the region covered by moving tracked points",
    )
    register(
        "dmt_plugins.maskers.onnx_masker:OnnxMasker",
        name="onnx",
        summary="object masks from a user's salient-object ONNX model (U2Net-style)",
    )
    register(
        "dmt_plugins.maskers.files:FileMasker",
        name="files",
        summary="object masks read from a folder of images, one per frame",
    )
    register(
        "dmt_plugins.maskers.propagate:PropagatingMasker",
        name="propagate",
        summary="masks of every frame from one or a few keyframe masks",
    )
    register(
        "dmt_plugins.maskers.select:SelectingMasker",
        name="select",
        summary="the object picked by a box and clicks on one frame, propagated",
    )
    register(
        "dmt_plugins.maskers.sam:SamMasker",
        name="sam",
        summary="a promptable segmenter's masks (SAM 2 in ONNX), prompted by tracks",
    )
    register(
        "dmt_plugins.maskers.background:BackgroundMasker",
        name="background",
        summary="object masks from a plain background's colour (renders, studio)",
    )
    register(
        "dmt_plugins.maskers.auto:AutoMasker",
        name="auto",
        summary="chooses: background colour on a plain ground, else moving region",
    )
