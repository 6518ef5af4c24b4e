"""Builtin track sources."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_trackers(register: Register) -> None:
    register("dmt_plugins.trackers.lk:LucasKanadeTracker")
    register("dmt_plugins.trackers.flow:FlowTracker")
    register("dmt_plugins.trackers.vertices:VertexTracker")
    register("dmt_plugins.trackers.onnx_tracker:OnnxTracker")
