"""Builtin track sources."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_trackers(register: Register) -> None:
    register(
        "dmt_plugins.trackers.lk:LucasKanadeTracker",
        name="lk",
        summary="pyramidal Lucas-Kanade (OpenCV), bidirectional, forward-backward checked",
    )
    register(
        "dmt_plugins.trackers.flow:FlowTracker",
        name="flow",
        summary="dense optical flow (OpenCV DIS, Farneback, DeepFlow, TV-L1) chained into tracks",
    )
    register(
        "dmt_plugins.trackers.vertices:VertexTracker",
        name="vertices",
        summary="exact tracks from a 3D animation's projected vertices (npz, CSV or JSON file)",
    )
    register(
        "dmt_plugins.trackers.onnx_tracker:OnnxTracker",
        name="onnx",
        summary="a learned point tracker (CoTracker-style ONNX export) in sliding windows",
    )
