"""The Lottie export in two independent native players, Samsung's rlottie and ThorVG (their
PyPI ctypes bindings, ``rlottie-python`` and ``thorvg-python``): every sampled frame matches
skia drawing the exact control points (ink IoU >= 0.95) and differs clearly from the frame
before; ThorVG's SVG renderer on the static SVGs; and the ``.lottie`` read back by
LottieFiles' own library (npm's
``@dotlottie/dotlottie-js``). lottie-web and dotlottie-web in Chromium are
tests/plugins/exporters/test_browser.py. A player that is not installed skips with its reason
(``make install``
and ``make web-tools`` install them)."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from dmt_core.testing import samples
from dmt_plugins.exporters.dotlottie import DotLottieExporter
from dmt_plugins.exporters.frame_based import sample
from dmt_plugins.exporters.lottie import LottieExporter
from dmt_plugins.exporters.svg import AnimatedSvgExporter, SvgFramesExporter
from tests.plugins.exporters.test_exporters import iou, skia_frame
from tests.support import WEB

FPS = 10
FRAMES = (2, 6, 9)


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory):
    """The browser test's animation (8 strokes, 3-5 px), its Lottie at the default tolerance."""
    thin = samples.sample_animation(
        strokes=8, degree=6, canvas_size=(200, 160), duration=1.0, fps=6
    )
    animation = dataclasses.replace(thin, widths=thin.widths * 2)
    path = tmp_path_factory.mktemp("players") / "a.json"
    LottieExporter().export(animation, path, FPS)
    return path, animation


def on_paper(image) -> np.ndarray:
    """A player's RGBA frame over white, as grey levels (255: paper)."""
    rgba = np.asarray(image.convert("RGBA"), dtype=np.float64)
    alpha = rgba[..., 3:] / 255
    return (rgba[..., :3] * alpha + 255 * (1 - alpha)).mean(axis=-1)


def rlottie_frames(path: Path, frames: tuple[int, ...]) -> dict[int, np.ndarray]:
    rlottie = pytest.importorskip("rlottie_python", reason="pip install rlottie-python")
    with rlottie.LottieAnimation.from_file(str(path)) as player:
        return {k: on_paper(player.render_pillow_frame(frame_num=k)) for k in frames}


def thorvg_frames(path: Path, frames: tuple[int, ...], size) -> dict[int, np.ndarray]:
    tvg = pytest.importorskip("thorvg_python", reason="pip install thorvg-python")
    engine = tvg.Engine(threads=0)
    canvas = tvg.SwCanvas(engine)
    canvas.set_target(*size)
    player = tvg.LottieAnimation(engine)
    picture = player.get_picture()
    assert picture.load_data(path.read_bytes(), "lottie", None, True) == tvg.Result.SUCCESS
    picture.set_size(*size)
    canvas.add(picture)
    shown = {}
    for k in frames:
        player.set_frame(k)
        canvas.update()
        canvas.draw(True)
        canvas.sync()
        shown[k] = on_paper(canvas.get_pillow())
    return shown


def thorvg_svg(path: Path, size) -> np.ndarray:
    """ThorVG's picture of an SVG file (it has no SMIL clock: the file's own attributes)."""
    tvg = pytest.importorskip("thorvg_python", reason="pip install thorvg-python")
    engine = tvg.Engine(threads=0)
    canvas = tvg.SwCanvas(engine)
    canvas.set_target(*size)
    picture = tvg.Picture(engine)
    assert picture.load_data(path.read_bytes(), "svg", None, True) == tvg.Result.SUCCESS
    canvas.add(picture)
    canvas.update()
    canvas.draw(True)
    canvas.sync()
    return on_paper(canvas.get_pillow())


def check(shown: dict[int, np.ndarray], animation, player: str) -> None:
    sampled = sample(animation, FPS)
    for k, frame in shown.items():
        truth = skia_frame(sampled.points[k], sampled.widths[k], animation.canvas_size)
        before = skia_frame(sampled.points[k - 1], sampled.widths[k - 1], animation.canvas_size)
        same, other = iou(frame, truth), iou(frame, before)
        assert same >= 0.95, (player, k, same)
        assert other < same - 0.1, (player, k, same, other)


def test_rlottie_plays_the_lottie(exported) -> None:
    path, animation = exported
    check(rlottie_frames(path, FRAMES), animation, "rlottie")


def test_thorvg_plays_the_lottie(exported) -> None:
    path, animation = exported
    check(thorvg_frames(path, FRAMES, animation.canvas_size), animation, "thorvg")


def test_thorvg_draws_the_svg_frames(exported, tmp_path: Path) -> None:
    """ThorVG's SVG renderer on the static per-frame SVGs (svg-frames) and on the animated SVG
    as a player without SMIL shows it (its first frame)."""
    _, animation = exported
    SvgFramesExporter().export(animation, tmp_path / "frames", FPS)
    size = animation.canvas_size
    shown = {k: thorvg_svg(tmp_path / "frames" / f"frame_{k:05d}.svg", size) for k in FRAMES}
    check(shown, animation, "thorvg-svg")
    AnimatedSvgExporter().export(animation, tmp_path / "a.svg", FPS)
    exact = sample(animation, FPS)
    first = skia_frame(exact.points[0], exact.widths[0], size)
    assert iou(thorvg_svg(tmp_path / "a.svg", size), first) >= 0.95


DOTLOTTIE_JS = WEB / "node_modules/@dotlottie/dotlottie-js"


@pytest.mark.skipif(
    not (shutil.which("node") and DOTLOTTIE_JS.exists()),
    reason="needs node and npm's @dotlottie/dotlottie-js in tests/web",
)
def test_dotlottie_reads_back_in_lottiefiles_own_library(exported, tmp_path: Path) -> None:
    """The manifest passes the library's ManifestSchema and the animation it finds is the
    Lottie export itself."""
    path, animation = exported
    DotLottieExporter().export(animation, tmp_path / "a.lottie", FPS)
    done = subprocess.run(
        ["node", str(WEB / "dotlottie-read.mjs"), str(tmp_path / "a.lottie")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    read = json.loads(done.stdout)
    assert read["manifest"]["version"] == "2"
    assert read["animations"] == {"sketch": json.loads(path.read_text())}


@pytest.mark.parametrize("player", ["rlottie", "thorvg"])
def test_the_reader_plays_what_the_players_play(exported, tmp_path: Path, player: str) -> None:
    """At a loose tolerance (3 px) the file's interpolation differs visibly from the exact
    strokes: each player's frames match what dmt's reader says the file shows, better than
    they match the exact strokes. This is what makes the reader's error figures a player's."""
    from dmt_plugins.exporters.playback import play_lottie

    _, straight = exported  # its strokes drift on straight lines: bend them
    wiggle = np.random.default_rng(3).normal(0, 10, straight.coefficients.shape)
    animation = dataclasses.replace(
        straight, coefficients=(straight.coefficients + wiggle).astype(np.float32)
    )
    path = tmp_path / "loose.json"
    LottieExporter(LottieExporter.Options(tolerance=3.0)).export(animation, path, FPS)
    played, exact = play_lottie(path), sample(animation, FPS)
    size = animation.canvas_size
    frames = (3, 5, 8)
    shown = (
        rlottie_frames(path, frames) if player == "rlottie" else thorvg_frames(path, frames, size)
    )
    for k, frame in shown.items():
        read = iou(frame, skia_frame(played.points[k], played.widths[k], size))
        truth = iou(frame, skia_frame(exact.points[k], exact.widths[k], size))
        assert read >= 0.95 and read > truth + 0.03, (player, k, read, truth)


def test_a_player_addresses_each_stroke_by_its_layer_name(exported) -> None:
    """rlottie recolours one stroke by keypath (its layer, ``stroke 03``): red ink appears
    exactly where that stroke alone is drawn; a name no layer has recolours nothing."""
    rlottie = pytest.importorskip("rlottie_python", reason="pip install rlottie-python")
    path, animation = exported
    red = rlottie.LottieAnimationProperty.LOTTIE_ANIMATION_PROPERTY_STROKECOLOR

    def reds(keypath: str) -> np.ndarray:
        with rlottie.LottieAnimation.from_file(str(path)) as player:
            player.lottie_animation_property_override(red, keypath, 1.0, 0.0, 0.0)
            rgba = np.asarray(player.render_pillow_frame(frame_num=6).convert("RGBA"), float)
        return (rgba[..., 3] > 128) & (rgba[..., 0] > 150) & (rgba[..., 1] < 100)

    frame = sample(animation, FPS)
    alone = skia_frame(frame.points[6, 2:3], frame.widths[6, 2:3], animation.canvas_size) < 128
    recoloured = reds("stroke 03.**")
    assert recoloured.sum() > 50 and iou(recoloured, alone) >= 0.8
    assert not reds("stroke 42.**").any()
