"""Builtin rasterizers."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_rasterizers(register: Register) -> None:
    register("dmt_plugins.rasterizers.soft:SoftRasterizer")
