"""Exports in the video's own frame (--placement video) and the overlay exporter."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import SketchAnimation
from dmt_core.data.placement import in_video_frame, place
from dmt_core.errors import InputError
from dmt_core.motion.canvas_box import CanvasBox
from dmt_core.pipeline.output.export import export_animation
from dmt_core.testing import samples
from dmt_plugins.exporters.overlay import OverlayExporter
from dmt_plugins.exporters.style import parse_colour
from dmt_plugins.exporters.svg import AnimatedSvgExporter

BOX = (30.5, -12.0, 160.0)
VIDEO_SIZE = (200, 120)


def recorded(animation: SketchAnimation, **canvas: object) -> SketchAnimation:
    """``animation`` with a record of where its canvas lies in a 200 x 120 video."""
    record = {"video_indices": list(range(8)), "box": list(BOX), "video_size": list(VIDEO_SIZE)}
    return SketchAnimation(
        animation.coefficients,
        animation.widths,
        animation.canvas_size,
        animation.duration,
        animation.fps,
        animation.basis,
        {"canvas": {**record, **canvas}},
    )


@pytest.mark.parametrize("basis", ["bernstein", "power", "bspline"])
def test_placed_points_are_the_canvas_points_mapped_to_the_video(basis: str) -> None:
    base = samples.sample_animation(strokes=3, degree=5, canvas_size=(64, 64))
    animation = recorded(SketchAnimation(base.coefficients, base.widths, (64, 64), 1.0, 8.0, basis))
    placed = in_video_frame(animation)
    where = CanvasBox(BOX, 64)
    times = np.linspace(0, 1, 11)
    np.testing.assert_allclose(
        placed.control_points(times),
        where.to_video(animation.control_points(times)),
        atol=1e-3,
    )
    np.testing.assert_allclose(
        placed.widths_at(times), animation.widths_at(times) * 160 / 64, rtol=1e-6
    )
    assert placed.canvas_size == VIDEO_SIZE and placed.duration == animation.duration
    assert in_video_frame(placed) is placed  # placing twice changes nothing


def test_placement_needs_the_canvas_record() -> None:
    with pytest.raises(InputError, match="run `dmt run` again"):
        in_video_frame(samples.sample_animation())
    with pytest.raises(InputError, match="unknown placement 'page'; choose crop or video"):
        place(samples.sample_animation(), "page")
    assert place(samples.sample_animation(), "crop") == samples.sample_animation()


def test_svg_in_the_video_frame(tmp_path: Path) -> None:
    animation = recorded(samples.sample_animation(canvas_size=(64, 64)))
    path = tmp_path / "a.svg"
    export_animation(animation, [AnimatedSvgExporter()], [path], placement="video")
    header = path.read_text().split("\n", 1)[0]
    assert 'width="200" height="120" viewBox="0 0 200 120"' in header
    first = re.search(r'<path [^>]*?d="M([-\d.]+) ([-\d.]+)', path.read_text())
    assert first is not None
    expected = CanvasBox(BOX, 64).to_video(animation.control_points(0.0)[0, 0, 0]) + 0.5
    np.testing.assert_allclose([float(first[1]), float(first[2])], expected, atol=0.01)


def test_overlay_options_are_checked() -> None:
    np.testing.assert_array_equal(parse_colour("#FF8000"), [255, 128, 0])
    with pytest.raises(InputError, match="is not #RRGGBB"):
        OverlayExporter(OverlayExporter.Options(colour="red")).validate()


def test_overlay_without_its_video_says_how_to_give_it(tmp_path: Path) -> None:
    animation = recorded(samples.sample_animation(canvas_size=(64, 64)))
    with pytest.raises(InputError, match=r"-O exporter\.overlay\.video=PATH"):
        OverlayExporter().export(animation, tmp_path / "a.mp4", 8.0)
    assert not (tmp_path / "a.mp4").exists()


@pytest.fixture(scope="module")
def wide_clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, np.ndarray]:
    """A textured, outlined ellipse crossing a 160 x 96 frame (wider than high, so the
    placement is neither the identity nor a plain scale): frames, masks, (T, H, W) bool masks."""
    folder = tmp_path_factory.mktemp("wide")
    frames, masks = folder / "frames", folder / "masks"
    frames.mkdir()
    masks.mkdir()
    rng = np.random.default_rng(3)
    texture = cv2.GaussianBlur(rng.uniform(40, 200, (96, 160, 3)).astype(np.float32), (0, 0), 2)
    regions = []
    for t in range(8):
        region = np.zeros((96, 160), np.uint8)
        cv2.ellipse(region, (50 + 7 * t, 50), (24, 15), 10 * t, 0, 360, 1, -1)
        image = np.where(region[..., None] > 0, np.roll(texture, 7 * t, 1), 235).astype(np.uint8)
        cv2.ellipse(image, (50 + 7 * t, 50), (24, 15), 10 * t, 0, 360, (30, 30, 30), 2)
        cv2.imwrite(str(frames / f"{t:05d}.png"), image)
        cv2.imwrite(str(masks / f"{t:05d}.png"), region * 255)
        regions.append(region > 0)
    return frames, masks, np.stack(regions)


def test_overlay_strokes_lie_on_the_object(wide_clip, tmp_path: Path) -> None:
    frames, masks, regions = wide_clip
    out = tmp_path / "out"
    result = CliRunner().invoke(
        cli,
        [
            str(a)
            for a in (
                "run",
                frames,
                "--masks",
                masks,
                "--fps",
                8,
                "-o",
                out,
                "--iterations",
                20,
                "--strokes",
                8,
                "--size",
                64,
                "-q",
                "--exporter",
                "overlay",
                "--exporter",
                "svg",
                "-O",
                "exporter.overlay.fade=0",
            )
        ],
    )
    assert result.exit_code == 0, result.output
    assert json.loads((out / "run.json").read_text())["placement"] == "crop"
    assert 'viewBox="0 0 64 64"' in (out / "sketch.svg").read_text()
    placed = tmp_path / "placed.svg"
    result = CliRunner().invoke(
        cli,
        [
            str(a)
            for a in (
                "export",
                out / "animation.dmt",
                "--exporter",
                "svg",
                "--placement",
                "video",
                "-o",
                placed,
            )
        ],
    )
    assert result.exit_code == 0, result.output
    assert 'viewBox="0 0 160 96"' in placed.read_text()
    reader = cv2.VideoCapture(str(out / "sketch-overlay.mp4"))
    ink, on_object = 0, 0
    near = [cv2.dilate(r.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0 for r in regions]
    for k in range(len(regions)):
        ok, shown = reader.read()
        assert ok, f"the overlay has fewer than {len(regions)} frames"
        assert shown.shape == (96, 160, 3)
        source = cv2.imread(str(frames / f"{k:05d}.png")).astype(int)
        stroke = np.abs(shown.astype(int) - source).sum(-1) > 120
        ink += int(stroke.sum())
        on_object += int((stroke & near[k]).sum())
    assert ink > 50, "no strokes found in the overlay"
    assert on_object / ink > 0.95, f"{1 - on_object / ink:.1%} of the ink is off the object"
