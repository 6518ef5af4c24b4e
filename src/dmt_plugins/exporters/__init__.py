"""Builtin exporters."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register

_EXPORTERS = (
    (
        "native:NativeExporter",
        "dmt",
        "dmt's native editable master (.dmt): trajectories, widths, canvas, metadata",
    ),
    (
        "svg:AnimatedSvgExporter",
        "svg",
        "one SMIL-animated SVG (plays in browsers), cubic paths, round caps",
    ),
    ("svg:SvgFramesExporter", "svg-frames", "a folder of static SVG files, one per output frame"),
    (
        "lottie:LottieExporter",
        "lottie",
        "Lottie JSON (lottie-web, Bodymovin), keyframes fitted to the motion",
    ),
    (
        "dotlottie:DotLottieExporter",
        "dotlottie",
        "dotLottie (.lottie): the Lottie export zipped with its manifest",
    ),
    (
        "sticker:StickerExporter",
        "sticker",
        "Telegram animated sticker (.tgs): 512 px, 60 fps, <= 3 s, <= 64 KB",
    ),
    ("raster:GifExporter", "gif", "animated GIF, looping, exact frame timing, compact palette"),
    ("raster:PngFramesExporter", "png", "a folder of anti-aliased PNG frames"),
    ("raster:Mp4Exporter", "mp4", "MP4 video of the sketch (OpenCV, mp4v)"),
    ("overlay:OverlayExporter", "overlay", "the source video with the sketch drawn over it (MP4)"),
)


@hookimpl
def dmt_register_exporters(register: Register) -> None:
    for target, name, summary in _EXPORTERS:
        register(f"dmt_plugins.exporters.{target}", name=name, summary=summary)
