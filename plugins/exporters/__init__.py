"""Builtin exporters."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.hookspecs import Register


@hookimpl
def dmt_register_exporters(register: Register) -> None:
    register(
        "dmt_plugins.exporters.native:NativeExporter",
        name="dmt",
        summary="dmt's native editable master (.dmt): trajectories, widths, canvas, metadata",
    )
