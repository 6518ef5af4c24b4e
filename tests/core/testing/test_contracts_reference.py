"""The contracts pass for correct implementations of the types without a builtin yet."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dmt_core.testing import (
    EncoderContract,
    ExporterContract,
    LossContract,
    RasterizerContract,
    ReadBack,
    TrackerContract,
)
from tests.support.reference_plugins import (
    DenseRasterizer,
    ForwardLKTracker,
    ImageL2Loss,
    JsonLinesExporter,
    RandomConvEncoder,
)


class TestForwardLKTracker(TrackerContract):
    plugin = ForwardLKTracker


class TestRandomConvEncoder(EncoderContract):
    plugin = RandomConvEncoder


class TestDenseRasterizer(RasterizerContract):
    plugin = DenseRasterizer


class TestImageL2Loss(LossContract):
    plugin = ImageL2Loss


class TestJsonLinesExporter(ExporterContract):
    """A format the kit has no reader for: its reader is part of its contract."""

    plugin = JsonLinesExporter

    def read_back(self, path: Path) -> ReadBack:
        header, *frames = (json.loads(line) for line in path.read_text().splitlines())
        return ReadBack(
            frames=len(frames),
            canvas_size=tuple(header["canvas"]),
            duration=len(frames) / header["fps"],
            points=np.array(frames[0]["points"]),
        )
