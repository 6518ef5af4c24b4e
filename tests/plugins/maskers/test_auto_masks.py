"""No mask given: the ``auto`` masker picks ``background`` on a plain ground, else ``tracks``, and
says so; every run says how much of the frame its masks cover, and warns at the extremes."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import Video
from dmt_core.notes import collect_notes
from dmt_core.testing import MaskerContract, samples
from dmt_core.testing.maskers import region_j
from dmt_plugins.maskers.auto import AutoMasker
from dmt_plugins.maskers.background import BackgroundMasker, plain_background


class TestBackgroundMasker(MaskerContract):
    plugin = BackgroundMasker
    distribution = "dmt-sketch"

    def test_finds_the_square_on_its_plain_ground(self, instance: Any, video: Video) -> None:
        found, truth = instance.masks(video), samples.sample_masks()
        assert min(region_j(f, t) for f, t in zip(found, truth, strict=True)) > 0.8


class TestAutoMasker(MaskerContract):
    plugin = AutoMasker
    distribution = "dmt-sketch"


def test_auto_chooses_by_the_background_and_says_so(tmp_path: Path) -> None:
    plain = Video.open(samples.write_sample_video(tmp_path / "plain"))
    with collect_notes() as notes:
        chosen = AutoMasker().choose(plain)
    assert chosen.name == "background" and "chose 'background'" in notes[0]["message"]
    rng = np.random.default_rng(0)
    busy = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)  # a textured, not plain, ground
    assert plain_background(samples.sample_frames(1)[0]) and not plain_background(busy)


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return samples.write_demo_clip(tmp_path_factory.mktemp("clip"), frames=6, size=64)


def test_a_run_without_masks_says_which_masker_and_records_it(clip, tmp_path: Path) -> None:
    frames, _ = clip
    out = tmp_path / "out"
    result = CliRunner().invoke(
        cli,
        [
            "run",
            str(frames),
            "-o",
            str(out),
            "--iterations",
            "2",
            "--strokes",
            "2",
            "--size",
            "32",
            "-q",
        ],
    )
    assert result.exit_code == 0, result.output
    assert "note: masker 'auto' chose 'background'" in result.output
    record = json.loads((out / "run.json").read_text())
    assert record["masks"]["masker"] == "auto" and 0.01 < record["masks"]["frame_share"] < 0.9
    said = next(n["message"] for n in record["notes"] if "cover" in n["message"])
    assert f"cover {100 * record['masks']['frame_share']:.1f}% of the video frame" in said
    assert any("chose 'background'" in n["message"] for n in record["notes"])


def test_masks_covering_almost_everything_get_a_warning(clip, tmp_path: Path, caplog) -> None:
    frames, masks = clip
    full = tmp_path / "full"
    full.mkdir()
    import cv2

    for path in sorted(masks.iterdir()):
        cv2.imwrite(str(full / path.name), np.full((64, 64), 255, np.uint8))
    result = CliRunner().invoke(
        cli, ["mask", str(frames), "--masks", str(full), "-o", str(tmp_path / "m"), "-q"]
    )
    assert result.exit_code == 0, result.output
    assert "warning: the masks cover almost all of the frame" in result.output
    assert "--mask FILE" in result.output and "--masker NAME" in result.output
    quiet = CliRunner().invoke(
        cli, ["mask", str(frames), "--masker", "none", "-o", str(tmp_path / "n"), "-q"]
    )
    assert "warning" not in quiet.output  # `none` is what it says
    assert logging.getLogger("dmt").handlers == []  # the CLI's handler is gone afterwards


def test_the_moving_region_masker_reports_its_tracking_inside_masking(tmp_path: Path) -> None:
    """Its own tracking is part of masking (``masking: tracking``), not the run's tracking bar,
    and it tracks with the pipeline's default tracker unless told otherwise."""
    from dmt_core.pipeline.settings.run_plugins import DEFAULT_PLUGINS
    from dmt_core.testing.inputs import ProgressRecorder
    from dmt_plugins.maskers.motion import MotionMasker

    video = Video.open(samples.write_sample_video(tmp_path / "clip"))
    recorder = ProgressRecorder()
    MotionMasker().masks(video, progress=recorder)
    recorder.assert_well_formed()
    assert {u.stage for u in recorder.updates} == {"masking: tracking", "masking"}
    assert (
        MotionMasker().options.tracker == AutoMasker().options.tracker == DEFAULT_PLUGINS["tracker"]
    )
