"""Export-time style: colours (one, a palette, sampled from the video), width scale, opacity,
caps, joins and the page, in Lottie (rlottie, ThorVG), SVG (ThorVG; Chromium in
tests/plugins/exporters/test_browser.py) and the rasters (GIF, PNG, MP4 read back by Pillow and
OpenCV)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from dmt_cli.main import cli
from dmt_core import SketchAnimation
from dmt_core.errors import InputError
from dmt_core.testing import samples
from dmt_plugins.exporters.lottie import LottieExporter
from dmt_plugins.exporters.raster import GifExporter, Mp4Exporter, PngFramesExporter
from dmt_plugins.exporters.style import StyleOptions, check_style, parse_colour
from dmt_plugins.exporters.svg import SvgFramesExporter

SIZE = (120, 90)
PALETTE = "#ff0000,#00ff00,#0000ff"
PAGE = (32, 48, 64)
STYLED = {"colour": PALETTE, "opacity": 0.5, "background": "#203040", "width_scale": 2.0}
ROWS = (20, 45, 70)  # each stroke's y; x from 30 to 90
WIDTH = 4.0  # 8 px once scaled


def bars() -> SketchAnimation:
    """Three still horizontal strokes, one a row, far apart."""
    lines = [np.linspace((30.0, y), (90.0, y), 4) for y in ROWS]
    coefficients = np.stack(lines)[:, :, None, :].astype(np.float32)
    widths = np.full((1, 3), WIDTH, np.float32)
    return SketchAnimation(coefficients, widths, SIZE, 0.5, 4)


def rgb_over_white(image: Image.Image) -> np.ndarray:
    rgba = np.asarray(image.convert("RGBA"), dtype=np.float64)
    alpha = rgba[..., 3:] / 255
    return rgba[..., :3] * alpha + 255 * (1 - alpha)


def rlottie_rgb(path: Path) -> np.ndarray:
    rlottie = pytest.importorskip("rlottie_python", reason="pip install rlottie-python")
    with rlottie.LottieAnimation.from_file(str(path)) as player:
        return rgb_over_white(player.render_pillow_frame(frame_num=0))


def thorvg_rgb(path: Path, kind: str) -> np.ndarray:
    tvg = pytest.importorskip("thorvg_python", reason="pip install thorvg-python")
    engine = tvg.Engine(threads=0)
    canvas = tvg.SwCanvas(engine)
    canvas.set_target(*SIZE)
    if kind == "lottie":
        player = tvg.LottieAnimation(engine)
        picture = player.get_picture()
    else:
        picture = tvg.Picture(engine)
    assert picture.load_data(path.read_bytes(), kind, None, True) == tvg.Result.SUCCESS
    if kind == "lottie":
        picture.set_size(*SIZE)
        player.set_frame(0)
    canvas.add(picture)
    canvas.update()
    canvas.draw(True)
    canvas.sync()
    return rgb_over_white(canvas.get_pillow())


def check_styled(shown: np.ndarray, who: str) -> None:
    """Each bar's middle: half its palette colour over the page; the page elsewhere; bars
    8 px thick (width 4 scaled by 2)."""
    for colour, y in zip(PALETTE.split(","), ROWS, strict=True):
        expected = 0.5 * np.array(parse_colour(colour)) + 0.5 * np.array(PAGE)
        assert np.abs(shown[y, 60] - expected).max() <= 6, (who, y, shown[y, 60], expected)
        column = np.abs(shown[:, 60] - PAGE).max(axis=1) > 20  # ink in column x = 60
        thick = int(column[y - 8 : y + 9].sum())
        assert 7 <= thick <= 9, (who, y, thick)
    assert np.abs(shown[5, 5] - PAGE).max() <= 2, (who, shown[5, 5])


def ends(shown: np.ndarray, y: int) -> tuple[int, int]:
    """The first and last column with ink on row ``y`` (on white)."""
    inked = np.nonzero(shown[y].min(axis=1) < 128)[0]
    return int(inked[0]), int(inked[-1])


@pytest.mark.parametrize("player", ["rlottie", "thorvg"])
def test_lottie_takes_the_style(tmp_path: Path, player: str) -> None:
    path = tmp_path / "a.json"
    LottieExporter(LottieExporter.Options(**STYLED)).export(bars(), path, 4)
    render = rlottie_rgb if player == "rlottie" else lambda p: thorvg_rgb(p, "lottie")
    check_styled(render(path), player)
    layers = json.loads(path.read_text())["layers"]
    assert layers[-1]["ty"] == 1 and layers[-1]["sc"] == "#203040"  # the page, under all
    for cap, reach in (("butt", 0), ("round", 4), ("square", 4)):
        options = LottieExporter.Options(cap=cap, width_scale=2.0)
        LottieExporter(options).export(bars(), tmp_path / f"{cap}.json", 4)
        first, last = ends(render(tmp_path / f"{cap}.json"), ROWS[0])
        assert abs(first - (30 - reach)) <= 1 and abs(last - (90 + reach)) <= 1, (cap, first)


def test_svg_takes_the_style_in_thorvg(tmp_path: Path) -> None:
    SvgFramesExporter(SvgFramesExporter.Options(**STYLED)).export(bars(), tmp_path / "f", 4)
    check_styled(thorvg_rgb(tmp_path / "f" / "frame_00000.svg", "svg"), "thorvg svg")
    for cap, reach in (("butt", 0), ("round", 4)):
        options = SvgFramesExporter.Options(cap=cap, width_scale=2.0)
        SvgFramesExporter(options).export(bars(), tmp_path / cap, 4)
        first, _ = ends(thorvg_rgb(tmp_path / cap / "frame_00000.svg", "svg"), ROWS[0])
        assert abs(first - (30 - reach)) <= 1, (cap, first)


def test_the_rasters_take_the_style(tmp_path: Path) -> None:
    PngFramesExporter(PngFramesExporter.Options(**STYLED)).export(bars(), tmp_path / "p", 4)
    check_styled(rgb_over_white(Image.open(tmp_path / "p" / "frame_00000.png")), "png")
    Mp4Exporter(Mp4Exporter.Options(**STYLED)).export(bars(), tmp_path / "a.mp4", 4)
    ok, frame = cv2.VideoCapture(str(tmp_path / "a.mp4")).read()
    assert ok
    shown = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB).astype(np.float64)
    for colour, y in zip(PALETTE.split(","), ROWS, strict=True):  # mp4v is lossy: loosely
        expected = 0.5 * np.array(parse_colour(colour)) + 0.5 * np.array(PAGE)
        assert np.abs(shown[y, 60] - expected).max() <= 24, (y, shown[y, 60])
    GifExporter(GifExporter.Options(**STYLED)).export(bars(), tmp_path / "a.gif", 4)
    check_styled(rgb_over_white(Image.open(tmp_path / "a.gif")), "gif")
    for cap, reach in (("butt", 0), ("square", 4), ("round", 4)):
        options = PngFramesExporter.Options(cap=cap, width_scale=2.0)
        PngFramesExporter(options).export(bars(), tmp_path / cap, 4)
        shown = rgb_over_white(Image.open(tmp_path / cap / "frame_00000.png"))
        first, last = ends(shown, ROWS[0])
        assert abs(first - (30 - reach)) <= 1 and abs(last - (90 + reach)) <= 1, (cap, first)


def test_a_transparent_page_stays_transparent(tmp_path: Path) -> None:
    options = {"background": "transparent", "colour": "#ff0000"}
    PngFramesExporter(PngFramesExporter.Options(**options)).export(bars(), tmp_path / "p", 4)
    rgba = np.asarray(Image.open(tmp_path / "p" / "frame_00000.png"))
    assert rgba.shape[-1] == 4 and rgba[5, 5, 3] == 0 and rgba[ROWS[0], 60, 3] == 255
    assert tuple(rgba[ROWS[0], 60, :3]) == (255, 0, 0)
    GifExporter(GifExporter.Options(**options)).export(bars(), tmp_path / "a.gif", 4)
    gif = Image.open(tmp_path / "a.gif").convert("RGBA")
    assert gif.getpixel((5, 5))[3] == 0 and gif.getpixel((60, ROWS[0])) == (255, 0, 0, 255)
    with pytest.raises(InputError, match="an MP4 has no transparency"):
        Mp4Exporter(Mp4Exporter.Options(background="transparent")).validate()


def test_bad_colours_are_refused_in_one_line() -> None:
    with pytest.raises(InputError, match="colour 'red' is not #RRGGBB"):
        check_style(StyleOptions(colour="#ff0000,red"))
    with pytest.raises(InputError, match="colour 'none' is not #RRGGBB"):
        check_style(StyleOptions(background="none"))


def test_video_colours_come_from_the_video_under_each_stroke(tmp_path: Path) -> None:
    """A run on the generated fish (orange shading, dark outline): strokes coloured from the
    video take the fish's colours, not the paper's nor the default black."""
    frames, masks = samples.write_demo_clip(tmp_path / "clip", frames=6, size=96)
    out = tmp_path / "run"
    result = CliRunner().invoke(
        cli,
        [
            str(a)
            for a in (
                "run",
                frames,
                "--fps",
                6,
                "--masks",
                masks,
                "-o",
                out,
                "--iterations",
                3,
                "--strokes",
                6,
                "--size",
                64,
                "-q",
                "--exporter",
                "svg-frames",
                "-O",
                "exporter.colour=video",
            )
        ],
    )
    assert result.exit_code == 0, result.output
    text = (out / "sketch-svg-frames" / "frame_00000.svg").read_text()
    colours = [parse_colour(c) for c in re.findall(r'stroke="(#[0-9a-f]{6})"', text)]
    assert len(colours) == 6
    # The fish is orange shading inside a dark brown (40, 30, 20) outline on white paper:
    # every stroke lies on one or the other, so every colour is of the fish (red over green
    # over blue, not the paper's white nor the default black) and the shading shows.
    of_the_fish = [r >= g >= b and r > b and r < 250 for r, g, b in colours]
    assert all(of_the_fish), colours
    assert sum(r > b + 20 for r, _, b in colours) >= 2, colours  # orange, not only outline
