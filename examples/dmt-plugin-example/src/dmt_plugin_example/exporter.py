"""Write the control-point trajectories of a sketch animation as a CSV table.

One row per (frame, stroke, control point), so the motion can be plotted or analysed in any
spreadsheet or with ``pandas.read_csv``. Columns: ``frame, time, t, stroke, point, x, y, width``
(``time`` in seconds, ``t`` the normalised time in [0, 1], ``x, y`` in pixels, ``width`` the
stroke's width in pixels at that frame).
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from typing import ClassVar

from dmt_core.data.animation import SketchAnimation
from dmt_core.data.atomic import atomic_path
from dmt_core.plugin.interfaces import BaseExporter
from dmt_core.plugin.options import option

COLUMNS = ("frame", "time", "t", "stroke", "point", "x", "y", "width")


@dataclass(frozen=True)
class CsvOptions:
    precision: int = option(3, "decimals kept in coordinates and widths", minimum=0, maximum=9)
    header: bool = option(True, "write the column names as the first row")


class CsvTrajectoryExporter(BaseExporter):
    """Control-point trajectories sampled at the output frame rate, as CSV."""

    name: ClassVar[str] = "csv"
    summary: ClassVar[str] = (
        "control-point trajectories as CSV, one row per frame, stroke and point"
    )
    suffix: ClassVar[str] = ".csv"
    Options: ClassVar[type] = CsvOptions

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        times = animation.frame_times(fps)
        points = animation.control_points(times)  # (T, S, P, 2)
        widths = animation.widths_at(times)  # (T, S)
        digits = self.options.precision
        with atomic_path(path) as temp, open(temp, "w", newline="", encoding="utf-8") as stream:
            writer = csv.writer(stream)
            if self.options.header:
                writer.writerow(COLUMNS)
            for frame, t in enumerate(times):
                when = (f"{frame / fps:.6f}", f"{t:.6f}")
                for stroke in range(animation.num_strokes):
                    width = f"{widths[frame, stroke]:.{digits}f}"
                    for point in range(animation.points_per_stroke):
                        x, y = points[frame, stroke, point]
                        writer.writerow(
                            (
                                frame,
                                *when,
                                stroke,
                                point,
                                f"{x:.{digits}f}",
                                f"{y:.{digits}f}",
                                width,
                            )
                        )
