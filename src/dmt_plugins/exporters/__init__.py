"""Builtin exporters."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register

#: The builtin exporters' classes (each states its name and summary).
_EXPORTERS = (
    "native:NativeExporter",
    "svg:AnimatedSvgExporter",
    "svg:SvgFramesExporter",
    "lottie:LottieExporter",
    "dotlottie:DotLottieExporter",
    "sticker:StickerExporter",
    "raster:GifExporter",
    "raster:PngFramesExporter",
    "raster:Mp4Exporter",
    "overlay:OverlayExporter",
)


@hookimpl
def dmt_register_exporters(register: Register) -> None:
    for target in _EXPORTERS:
        register(f"dmt_plugins.exporters.{target}")
