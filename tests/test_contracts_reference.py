"""The contracts pass for correct implementations of the types without a builtin yet."""

from __future__ import annotations

from dmt_core.testing import EncoderContract, LossContract, RasterizerContract, TrackerContract
from tests.reference_plugins import (
    DenseRasterizer,
    ForwardLKTracker,
    ImageL2Loss,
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
