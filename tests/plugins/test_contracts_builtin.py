"""Every builtin plugin passes its type's contract."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dmt_core.data.animation import SketchAnimation
from dmt_core.testing import ExporterContract, MaskerContract, samples
from dmt_plugins.exporters.native import NativeExporter
from dmt_plugins.maskers.files import FileMasker
from dmt_plugins.maskers.motion import MotionMasker
from dmt_plugins.maskers.onnx_masker import OnnxMasker
from dmt_plugins.maskers.whole import WholeFrameMasker


class TestNativeExporter(ExporterContract):
    plugin = NativeExporter
    distribution = "dmt-sketch"

    def test_round_trips_exactly(self, instance: Any, tmp_path: Path) -> None:
        path = self._export(instance, tmp_path)
        assert SketchAnimation.load(path) == self.make_animation()


class TestWholeFrameMasker(MaskerContract):
    plugin = WholeFrameMasker
    distribution = "dmt-sketch"
    finds_objects = False  # the whole frame, by design


class TestFileMasker(MaskerContract):
    plugin = FileMasker
    distribution = "dmt-sketch"

    def make_options(self, tmp_path: Path) -> Any:
        folder = samples.write_sample_masks(tmp_path / "masks")
        return FileMasker.Options(folder=folder)

    def test_reads_the_masks_back(self, instance: Any, video: Any) -> None:
        import numpy as np

        np.testing.assert_array_equal(instance.masks(video), samples.sample_masks())


class TestMotionMasker(MaskerContract):
    plugin = MotionMasker
    distribution = "dmt-sketch"
    masks_are_per_frame = False  # tracks of a range, so masks of a range
    # Its masks are discs around the points that move in each frame, and which of the square's
    # points pass the motion threshold changes from frame to frame: the centre wobbles by up to
    # 3.1 px (measured). Masks out of order are still 14 px off by the last frame.
    motion_tolerance = 3.5

    def make_options(self, tmp_path: Path) -> Any:
        return MotionMasker.Options(points=200, radius=0.06)

    def test_finds_the_moving_square(self, instance: Any, video: Any) -> None:

        found, truth = instance.masks(video), samples.sample_masks()
        overlap = (found & truth).sum() / (found | truth).sum()
        assert overlap > 0.5, overlap


class TestOnnxMasker(MaskerContract):
    plugin = OnnxMasker
    distribution = "dmt-sketch"

    def make_options(self, tmp_path: Path) -> Any:
        from tests.support.onnx_models import export_border_contrast

        model = export_border_contrast(tmp_path / "saliency.onnx", size=64)
        return OnnxMasker.Options(model=model, size=64, normalise="none", activation="sigmoid")

    def test_finds_the_square(self, instance: Any, video: Any) -> None:
        found, truth = instance.masks(video), samples.sample_masks()
        overlap = (found & truth).sum() / (found | truth).sum()
        assert overlap > 0.6, overlap

    def test_wrong_models_are_refused(self, tmp_path: Path, video: Any) -> None:
        import pytest

        from dmt_core.errors import InputError, PluginError
        from tests.support.onnx_models import export_wrong_model

        wrong = export_wrong_model(tmp_path / "wrong.onnx")
        with pytest.raises(PluginError, match=r"must return \(B, 1, h, w\)"):
            OnnxMasker(OnnxMasker.Options(model=wrong)).masks(video)
        with pytest.raises(InputError, match=r"needs its model: .*docs/"):
            OnnxMasker().masks(video)
