"""The builtin exporters: contracts, files re-parsed, pictures checked against skia."""

from __future__ import annotations

import dataclasses
import json
import re
import xml.etree.ElementTree as ElementTree
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from dmt_core import SketchAnimation
from dmt_core.testing import ExporterContract, samples
from dmt_plugins.exporters.dotlottie import DotLottieExporter
from dmt_plugins.exporters.frame_based import sample
from dmt_plugins.exporters.lottie import LottieExporter
from dmt_plugins.exporters.overlay import OverlayExporter
from dmt_plugins.exporters.playback import play_svg
from dmt_plugins.exporters.raster import (
    GifExporter,
    Mp4Exporter,
    PngFramesExporter,
    gif_durations_cs,
)
from dmt_plugins.exporters.sticker import StickerExporter
from dmt_plugins.exporters.svg import AnimatedSvgExporter, SvgFramesExporter

SVG = "{http://www.w3.org/2000/svg}"


def svg_canvas(root: ElementTree.Element) -> tuple[int, int]:
    _, _, width, height = (int(float(v)) for v in root.get("viewBox").split())
    return width, height


class TestAnimatedSvg(ExporterContract):
    plugin = AnimatedSvgExporter
    distribution = "dmt-sketch"

    def test_animations_have_a_value_per_key_time(self, instance, tmp_path) -> None:
        root = ElementTree.parse(self._export(instance, tmp_path)).getroot()
        for animate in root.iter(f"{SVG}animate"):
            times = animate.get("keyTimes").split(";")
            assert len(animate.get("values").split(";")) == len(times)

    def test_played_frames_match_the_declared_count(self, instance, tmp_path) -> None:
        path = self._export(instance, tmp_path)
        assert len(play_svg(path).points) == self._read(path).frames


class TestSvgFrames(ExporterContract):
    plugin = SvgFramesExporter
    distribution = "dmt-sketch"


class TestLottie(ExporterContract):
    plugin = LottieExporter
    distribution = "dmt-sketch"


class TestDotLottie(ExporterContract):
    plugin = DotLottieExporter
    distribution = "dmt-sketch"

    def test_holds_the_manifest_and_one_animation(self, instance, tmp_path) -> None:
        with zipfile.ZipFile(self._export(instance, tmp_path)) as archive:
            assert archive.namelist() == ["manifest.json", "a/sketch.json"]


class TestSticker(ExporterContract):
    """A sticker is 512 px at 60 fps whatever it is given: the kit's checks at 60 fps."""

    plugin = StickerExporter
    distribution = "dmt-sketch"
    export_fps = 60

    def expected_canvas_size(self, animation: SketchAnimation) -> tuple[int, int]:
        return (512, 512)

    def test_follows_the_frame_rate(self, instance, tmp_path) -> None:
        pytest.skip("a sticker plays at 60 fps whatever rate it is given (Telegram's rule)")


class TestGif(ExporterContract):
    plugin = GifExporter
    distribution = "dmt-sketch"


class TestPng(ExporterContract):
    plugin = PngFramesExporter
    distribution = "dmt-sketch"


class TestMp4(ExporterContract):
    plugin = Mp4Exporter
    distribution = "dmt-sketch"

    def test_is_deterministic(self, instance, tmp_path) -> None:
        pytest.skip(
            "MP4 bytes are not compared between two exports: OpenCV's encoder does not promise "
            "identical bytes (frames and size are checked)"
        )


class TestOverlay(TestMp4):
    """The overlay needs the video its animation was made from: the sample clip, written once."""

    plugin = OverlayExporter
    source: Path

    @pytest.fixture(autouse=True, scope="class")
    @classmethod
    def _sample_clip(cls, tmp_path_factory: pytest.TempPathFactory) -> None:
        cls.source = samples.write_sample_video(tmp_path_factory.mktemp("clip") / "clip")

    def make_animation(self) -> SketchAnimation:
        base = samples.sample_animation(canvas_size=(32, 32))
        canvas = {"video_indices": list(range(8)), "box": [10, 4, 40], "video_size": [64, 48]}
        return SketchAnimation(
            base.coefficients,
            base.widths,
            base.canvas_size,
            base.duration,
            base.fps,
            metadata={"source": str(self.source), "canvas": canvas},
        )

    def expected_canvas_size(self, animation: SketchAnimation) -> tuple[int, int]:
        return tuple(animation.metadata["canvas"]["video_size"])


def skia_frame(points: np.ndarray, widths: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    skia = pytest.importorskip("skia")
    surface = skia.Surface(*size)
    canvas = surface.getCanvas()
    canvas.clear(skia.ColorWHITE)
    for stroke, width in zip(points + 0.5, widths, strict=True):
        paint = skia.Paint(
            AntiAlias=True,
            Color=skia.ColorBLACK,
            Style=skia.Paint.kStroke_Style,
            StrokeWidth=float(width),
            StrokeCap=skia.Paint.kRound_Cap,
            StrokeJoin=skia.Paint.kRound_Join,
        )
        path = skia.Path()
        path.moveTo(*stroke[0])
        for k in range((len(stroke) - 1) // 3):
            path.cubicTo(*stroke[3 * k + 1], *stroke[3 * k + 2], *stroke[3 * k + 3])
        canvas.drawPath(path, paint)
    return surface.makeImageSnapshot().toarray()[..., :3].mean(-1)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float(((a < 128) & (b < 128)).sum() / ((a < 128) | (b < 128)).sum())


@pytest.fixture
def animation():
    thin = samples.sample_animation(
        strokes=6, degree=5, canvas_size=(160, 120), duration=1.0, fps=6
    )
    # 3-5 px strokes: at 1.5 px, ink IoU at a 0.5 threshold flips on half-covered pixels even
    # when two renderers differ by one grey level on average.
    return dataclasses.replace(thin, widths=thin.widths * 2)


def test_raster_exports_show_the_right_frames(animation, tmp_path: Path) -> None:
    fps = 12
    sampled = sample(animation, fps)
    GifExporter().export(animation, tmp_path / "a.gif", fps)
    PngFramesExporter().export(animation, tmp_path / "png", fps)
    Mp4Exporter().export(animation, tmp_path / "a.mp4", fps)
    capture = cv2.VideoCapture(str(tmp_path / "a.mp4"))
    with Image.open(tmp_path / "a.gif") as gif:
        for k in (0, 5, 11):
            truth = skia_frame(sampled.points[k], sampled.widths[k], animation.canvas_size)
            gif.seek(k)
            assert iou(np.asarray(gif.convert("L")), truth) >= 0.85
            png = np.asarray(Image.open(tmp_path / "png" / f"frame_{k:05d}.png"))
            assert iou(png, truth) >= 0.9
            assert np.abs(png - truth).mean() < 3  # grey levels of 255
            capture.set(cv2.CAP_PROP_POS_FRAMES, k)
            ok, frame = capture.read()
            assert ok and iou(frame.mean(-1), truth) >= 0.85
            neighbour = skia_frame(
                sampled.points[k ^ 1], sampled.widths[k ^ 1], animation.canvas_size
            )
            assert iou(png, neighbour) < iou(png, truth)


def test_gif_timing_carries_rounding_and_caps_at_50_fps(animation, tmp_path: Path) -> None:
    assert gif_durations_cs(6, 24) == [4, 4, 5, 4, 4, 4]
    assert sum(gif_durations_cs(240, 24)) == 1000
    GifExporter().export(animation, tmp_path / "fast.gif", 60)
    with Image.open(tmp_path / "fast.gif") as gif:
        assert gif.n_frames == animation.num_frames_at(50)
        assert gif.info["loop"] == 0
        durations = []
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info["duration"])
    assert sum(durations) == pytest.approx(1000, abs=10) and min(durations) >= 20


def test_bilevel_gifs_are_compact(animation, tmp_path: Path) -> None:
    GifExporter().export(animation, tmp_path / "bw.gif", 24)
    GifExporter(GifExporter.Options(palette="grey16")).export(animation, tmp_path / "grey.gif", 24)
    assert (tmp_path / "bw.gif").stat().st_size < (tmp_path / "grey.gif").stat().st_size


def test_svg_and_lottie_carry_the_control_points(animation, tmp_path: Path) -> None:
    fps = 12
    sampled = sample(animation, fps)
    SvgFramesExporter(SvgFramesExporter.Options(precision=3)).export(
        animation, tmp_path / "svg", fps
    )
    d = (
        ElementTree.parse(tmp_path / "svg" / "frame_00007.svg")
        .getroot()
        .find(f".//{SVG}path")
        .get("d")
    )
    numbers = np.array([float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", d)]).reshape(-1, 2)
    np.testing.assert_allclose(numbers, sampled.points[7, 0] + 0.5, atol=1e-3)
    every_frame = LottieExporter.Options(precision=3, tolerance=0)
    LottieExporter(every_frame).export(animation, tmp_path / "a.json", fps)
    document = json.loads((tmp_path / "a.json").read_text())
    sketch, *on_top = document["layers"]  # a null parent, then a layer per stroke, top first
    strokes = on_top[::-1]  # in drawing order: the last stroke is on top, as SVG paints it
    assert sketch["ty"] == 3 and [layer["nm"] for layer in strokes[:3]] == [
        "stroke 01",
        "stroke 02",
        "stroke 03",
    ]
    assert all(layer["ty"] == 4 and layer["parent"] == sketch["ind"] for layer in strokes)
    group = strokes[2]["shapes"][0]
    key = group["it"][0]["ks"]["k"][7]
    shape = key["s"][0]
    points = sampled.points[7, 2] + 0.5
    np.testing.assert_allclose(shape["v"], points[[0, 3]], atol=1e-3)
    np.testing.assert_allclose(np.array(shape["o"][0]) + shape["v"][0], points[1], atol=2e-3)
    np.testing.assert_allclose(np.array(shape["i"][1]) + shape["v"][1], points[2], atol=2e-3)
    keys = group["it"][0]["ks"]["k"]
    assert all("i" in k and "o" in k for k in keys[:-1]) and "i" not in keys[-1]


def test_lottie_validates_against_the_official_schema(animation, tmp_path: Path) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    lottie_specs = pytest.importorskip("lottie_specs")
    validator = jsonschema.Draft202012Validator(lottie_specs.load_specs())
    looped = samples.loop_animation()
    cases = [
        (animation, {"hold": False}),
        (animation, {"hold": True}),
        (animation, {"reveal": 0.2, "stagger": 0.01}),
        (looped, {}),
    ]
    for n, (shown, options) in enumerate(cases):
        path = tmp_path / f"a{n}.json"
        LottieExporter(LottieExporter.Options(**options)).export(shown, path, 10)
        errors = list(validator.iter_errors(json.loads(path.read_text())))
        assert not errors, (options, errors[0].message)


def test_each_stroke_is_one_named_svg_element(animation, tmp_path: Path) -> None:
    """Animated and static SVG: one <path> per stroke, id stroke-01 ... and class stroke."""
    AnimatedSvgExporter().export(animation, tmp_path / "a.svg", 12)
    SvgFramesExporter().export(animation, tmp_path / "frames", 12)
    for file in (tmp_path / "a.svg", tmp_path / "frames" / "frame_00003.svg"):
        paths = ElementTree.parse(file).getroot().findall(f".//{SVG}path")
        names = [f"stroke-{s:02d}" for s in range(1, animation.num_strokes + 1)]
        assert [p.get("id") for p in paths] == names
        assert {p.get("class") for p in paths} == {"stroke"}
