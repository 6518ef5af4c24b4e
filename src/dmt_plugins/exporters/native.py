"""The native ``.dmt`` exporter: the editable master every other format can be made from."""

from __future__ import annotations

import os
from typing import ClassVar

from dmt_core.data.animation import NATIVE_SUFFIX, SketchAnimation
from dmt_core.plugin.interfaces import BaseExporter


class NativeExporter(BaseExporter):
    """Writes :class:`SketchAnimation` in its own lossless format (see docs/formats.md).

    The file keeps the continuous trajectories, so the ``fps`` it is exported at does not change
    it: play or re-export it later at any frame rate.
    """

    name: ClassVar[str] = "dmt"
    summary: ClassVar[str] = (
        "dmt's native editable master (.dmt): trajectories, widths, canvas, metadata"
    )
    suffix: ClassVar[str] = NATIVE_SUFFIX

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        animation.save(path, force=True)
