"""The example exporter passes dmt's exporter contract, plus checks of its own."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from dmt_core.testing import ExporterContract, ReadBack
from dmt_plugin_example.exporter import COLUMNS, CsvTrajectoryExporter


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as stream:
        return list(csv.DictReader(stream))


class TestCsvTrajectoryExporter(ExporterContract):
    plugin = CsvTrajectoryExporter
    distribution = "dmt-plugin-example"

    def read_back(self, path: Path) -> ReadBack:
        """Frames, and the first frame's control points (the contract checks where they are)."""
        rows = read_rows(path)
        first = [(float(r["x"]), float(r["y"])) for r in rows if int(r["frame"]) == 0]
        strokes = len({r["stroke"] for r in rows})
        points = np.array(first).reshape(strokes, -1, 2)
        return ReadBack(frames=len({r["frame"] for r in rows}), canvas_size=None, points=points)

    def test_rows_hold_the_trajectories(self, tmp_path: Path) -> None:
        animation = self.make_animation()
        path = tmp_path / "out.csv"
        CsvTrajectoryExporter().export(animation, path, fps=self.export_fps)
        rows = read_rows(path)
        assert tuple(rows[0]) == COLUMNS
        frames = animation.num_frames_at(self.export_fps)
        assert len(rows) == frames * animation.num_strokes * animation.points_per_stroke
        last = [r for r in rows if int(r["frame"]) == frames - 1]
        xy = np.array([[float(r["x"]), float(r["y"])] for r in last]).reshape(
            animation.num_strokes, animation.points_per_stroke, 2
        )
        np.testing.assert_allclose(xy, animation.control_points(1.0)[0], atol=1e-3)
