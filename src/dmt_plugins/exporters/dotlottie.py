"""The ``dotlottie`` exporter: the Lottie export in the dotLottie container (``.lottie``,
version 2), the zip that LottieFiles' players and tools read.

The archive holds ``manifest.json`` (``version`` "2", ``generator``, one animation entry) and
the animation at ``a/<id>.json``, both deflated; entries are in a fixed order with a fixed
timestamp, so the same animation gives the same bytes. Options are the Lottie exporter's.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from typing import ClassVar

from dmt_core import __version__
from dmt_core.data.animation import SketchAnimation
from dmt_core.data.archive import write_member
from dmt_plugins.exporters.budget import write_within_budget
from dmt_plugins.exporters.frame_based import DrawingExporter
from dmt_plugins.exporters.lottie import LottieOptions, lottie_json

ANIMATION_ID = "sketch"


def manifest() -> dict:
    return {
        "version": "2",
        "generator": f"dmt {__version__}",
        "animations": [{"id": ANIMATION_ID}],
    }


class DotLottieExporter(DrawingExporter):
    """dotLottie; see the module."""

    name: ClassVar[str] = "dotlottie"
    summary: ClassVar[str] = "dotLottie (.lottie): the Lottie export zipped with its manifest"
    suffix: ClassVar[str] = ".lottie"
    Options: ClassVar[type] = LottieOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        def render(options: LottieOptions) -> bytes:
            return dotlottie_bytes(lottie_json(animation, fps, options))

        write_within_budget(path, self.options, render)


def dotlottie_bytes(lottie: str) -> bytes:
    """The dotLottie archive of one Lottie document."""
    members = {
        "manifest.json": json.dumps(manifest(), separators=(",", ":")),
        f"a/{ANIMATION_ID}.json": lottie,
    }
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, text in members.items():
            write_member(archive, name, text, compresslevel=9)
    return buffer.getvalue()
