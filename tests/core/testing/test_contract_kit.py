"""The contracts catch broken plugins (and honour expected_failures)."""

from __future__ import annotations

import pytest

BROKEN_EXPORTER = '''
import os
from dataclasses import dataclass
from dmt_core.plugin.interfaces import BaseExporter
from dmt_core.plugin.options import option
from dmt_core.testing import ExporterContract, ReadBack


@dataclass(frozen=True)
class Options:
    frames: int = option(0, "frames to write; 0 = as asked")


class SloppyExporter(BaseExporter):
    """Writes in place (no atomic rename), leaves a lock file and miscounts frames."""

    name = "sloppy"
    summary = "a broken exporter"
    suffix = ".txt"
    Options = Options

    def export(self, animation, path, fps):
        open(str(path) + ".lock", "w").close()
        count = self.options.frames or animation.num_frames_at(fps) + 1
        with open(path, "w") as stream:
            stream.write(str(count))


class TestSloppy(ExporterContract):
    plugin = SloppyExporter

    def read_back(self, path):
        return ReadBack(int(open(path).read()), None)
'''

BROKEN_MASKER = """
import numpy as np
from dmt_core.plugin.interfaces import BaseMasker
from dmt_core.testing import MaskerContract


class GreyMasker(BaseMasker):
    name = "grey"
    summary = "returns uint8 masks, one frame short, and never reports progress"

    def masks(self, video, progress=None):
        width, height = video.size
        return np.ones((len(video) - 1, height, width), np.uint8)


class TestGrey(MaskerContract):
    plugin = GreyMasker
    expected_failures = {
        "test_reports_progress": "known: no progress yet",
        "test_is_deterministic": "claimed broken but is not: strict xfail must flag it",
    }
"""

BAD_CLASS = """
from dataclasses import dataclass
from dmt_core.testing import TrackerContract


@dataclass
class Options:
    points: int = 3


class Tracker:
    name = "Not_Valid"
    summary = "x"
    Options = Options

    def __init__(self, options=None):
        self.options = options or Options()

    def track(self, video, queries=None, masks=None, progress=None):
        raise RuntimeError("not implemented")


class TestBad(TrackerContract):
    plugin = Tracker
"""


def outcomes(pytester: pytest.Pytester, source: str) -> dict[str, str]:
    pytester.makepyfile(test_plugin=source)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-rA")
    found = {}
    for line in result.outlines:
        for word in ("PASSED", "FAILED", "XFAIL", "XPASS", "SKIPPED", "ERROR"):
            if line.startswith(word + " "):
                test = line.split("::")[-1].split(" ")[0]
                found[test] = word
    return found


def test_exporter_contract_catches_leftovers_and_miscounts(pytester: pytest.Pytester) -> None:
    found = outcomes(pytester, BROKEN_EXPORTER)
    assert found["test_leaves_no_temporary_files"] == "FAILED"
    assert found["test_frame_count_and_canvas"] == "FAILED"
    assert found["test_writes_the_output"] == "PASSED"
    assert found["test_registers_under_declared_name"] == "PASSED"


def test_masker_contract_catches_dtype_and_count(pytester: pytest.Pytester) -> None:
    found = outcomes(pytester, BROKEN_MASKER)
    assert found["test_one_bool_mask_per_frame"] == "FAILED"
    assert found["test_reports_progress"] == "XFAIL"
    assert found["test_is_deterministic"] == "FAILED"  # strict: an unexpected pass fails


def test_shared_checks_catch_bad_declarations(pytester: pytest.Pytester) -> None:
    found = outcomes(pytester, BAD_CLASS)
    assert found["test_name_is_valid"] == "FAILED"
    assert found["test_options_are_documented_frozen_dataclass"] == "FAILED"
    assert found["test_is_a_valid_plugin_class"] == "FAILED"
    assert found["test_tracks_cover_the_clip"] == "FAILED"


BROKEN_OPTIONALS = """
import torch
from dmt_core.plugin.interfaces import BaseEncoder, BaseRasterizer, Encoding
from dmt_core.testing import EncoderContract, RasterizerContract


class FastPathEncoder(BaseEncoder):
    name = "fast-path"
    summary = "a fast path for frames that drifts from encode"

    def encode(self, images):
        pooled = images.mean(dim=(2, 3))
        return Encoding(pooled, (images[:, :, ::4, ::4],))

    def encode_targets(self, images):
        found = self.encode(images)
        return Encoding(found.embedding * 1.01, found.layers)


class OpaqueRasterizer(BaseRasterizer):
    name = "opaque"
    summary = "takes opacity and ignores it"

    def render(self, control_points, widths, size, opacity=None):
        height, width = size
        ys, xs = torch.meshgrid(torch.arange(height, dtype=control_points.dtype),
                                torch.arange(width, dtype=control_points.dtype), indexing="ij")
        centre = control_points.mean(dim=2)  # (B, S, 2)
        d = ((xs - centre[..., 0, None, None]) ** 2 + (ys - centre[..., 1, None, None]) ** 2)
        ink = torch.sigmoid((widths[..., None, None] ** 2 - d) / 2).amax(dim=1, keepdim=True)
        return 1 - ink


class TestFastPath(EncoderContract):
    plugin = FastPathEncoder


class TestOpaque(RasterizerContract):
    plugin = OpaqueRasterizer
"""


def test_optional_capabilities_are_checked(pytester: pytest.Pytester) -> None:
    found = outcomes(pytester, BROKEN_OPTIONALS)
    assert found["test_encode_targets_equals_encode"] == "FAILED"
    assert found["test_declares_its_input_size"] == "PASSED"
    assert found["test_saliency_map"] == "PASSED"  # the base class's default
    assert found["test_opacity"] == "FAILED"


def test_an_exporter_of_a_format_the_kit_cannot_read_fails_one_named_check(tmp_path) -> None:
    """A reader is part of the exporter contract: without one, test_can_be_read_back fails
    and says what to write; with one, the frames written are checked (tests/support/planted_bugs.py:
    ShortJsonLinesExporter)."""
    from dmt_core.testing import ExporterContract
    from tests.support.planted_bugs import run_check
    from tests.support.reference_plugins import JsonLinesExporter

    class WithoutReader(ExporterContract):
        plugin = JsonLinesExporter

    with pytest.raises(AssertionError, match="a reader is part of the exporter contract"):
        run_check(WithoutReader, "test_can_be_read_back", tmp_path, None)


def test_a_repeated_nan_is_reported_as_not_finite_not_as_non_determinism(tmp_path) -> None:
    import torch

    from dmt_core.testing import LossContract
    from tests.support.planted_bugs import run_check
    from tests.support.reference_plugins import ImageL2Loss

    class NanLoss(ImageL2Loss):
        def __call__(self, context):
            return super().__call__(context) * torch.tensor(float("nan"))

    class TestNan(LossContract):
        plugin = NanLoss

    with pytest.raises(AssertionError, match="the loss: the first result is not finite"):
        run_check(TestNan, "test_is_deterministic", tmp_path, None)


def test_tensors_built_on_the_cpu_whatever_the_input_are_caught(tmp_path) -> None:
    """The kit's device check runs on meta tensors: a rasterizer that builds its pixel grid
    without the input's device (as one written from the docs did) fails it by name."""
    import torch

    from dmt_core.testing import RasterizerContract
    from tests.support.planted_bugs import run_check
    from tests.support.reference_plugins import DenseRasterizer

    class CpuGridRasterizer(DenseRasterizer):
        def render(self, control_points, widths, size, opacity=None):
            grid = torch.zeros(size)  # on the CPU, whatever the input's device
            return super().render(control_points, widths, size, opacity) + grid

    class TestCpuGrid(RasterizerContract):
        plugin = CpuGridRasterizer

    run_check(TestCpuGrid, "test_follows_the_input_dtype", tmp_path, None)  # dtype alone: fine
    with pytest.raises(AssertionError, match="builds tensors on another device"):
        run_check(TestCpuGrid, "test_follows_the_input_device", tmp_path, None)
