"""Strokes that draw themselves on: the reveal's schedule, and the Lottie, SVG and GIF exports
played by rlottie, ThorVG and Pillow (Chromium: tests/plugins/exporters/test_browser.py): no ink on
the first
frame, the whole sketch on the reveal's last, and after it every frame equal to the export
without a reveal."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from dmt_core.errors import InputError
from dmt_core.testing import samples
from dmt_plugins.exporters.frame_based import sample
from dmt_plugins.exporters.lottie import LottieExporter
from dmt_plugins.exporters.raster import GifExporter
from dmt_plugins.exporters.reveal import RevealOptions, cut, ranks, reveal_of, stroke_lengths
from dmt_plugins.exporters.svg import SvgFramesExporter
from tests.plugins.exporters.test_players import rlottie_frames, thorvg_frames, thorvg_svg

FPS = 10
REVEAL = {"reveal": 0.5, "stagger": 0.1}  # 8 strokes: the last is whole at frame 12
WHOLE = 12
SHOWN = (0, 3, 6, WHOLE, 15, 19)


def reveal_animation():
    """Two seconds of 8 strokes 3-5 px wide (the browser test plays it too)."""
    thin = samples.sample_animation(
        strokes=8, degree=6, canvas_size=(200, 160), duration=2.0, fps=FPS
    )
    return dataclasses.replace(thin, widths=thin.widths * 2)


@pytest.fixture(scope="module")
def animation():
    return reveal_animation()


def test_the_schedule_starts_empty_and_ends_whole(animation) -> None:
    points = sample(animation, FPS).points
    reveal = reveal_of(points, FPS, RevealOptions(**REVEAL))
    assert reveal.last_frame == WHOLE
    assert np.all(reveal.drawn(0) == 0) and np.all(reveal.drawn(WHOLE) == 1)
    assert np.allclose(reveal.drawn(3), [0.6, 0.4, 0.2, 0, 0, 0, 0, 0])
    assert reveal_of(points, FPS, RevealOptions()) is None


def test_orders_rank_the_strokes(animation) -> None:
    first = sample(animation, FPS).points[0]
    longest = ranks(first, "largest")
    assert longest[np.argmax(stroke_lengths(first))] == 0
    assert sorted(longest.tolist()) == list(range(8))
    left = ranks(first, "left")
    assert left[np.argmin(first[..., 0].min(axis=1))] == 0


def test_a_reveal_longer_than_the_animation_is_refused(animation) -> None:
    points = sample(animation, FPS).points
    with pytest.raises(InputError, match=r"takes 2.6 s .* lasts 2 s; give a shorter"):
        reveal_of(points, FPS, RevealOptions(reveal=1.9, stagger=0.1))


def test_cut_keeps_the_first_share_of_the_length() -> None:
    line = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    np.testing.assert_allclose(cut(line, 0.75), [[0, 0], [10, 0], [10, 5]])
    np.testing.assert_allclose(cut(line, 0.25), [[0, 0], [5, 0]])


def ink(image: np.ndarray) -> int:
    return int((image < 128).sum())


def check_reveal(revealed: dict[int, np.ndarray], plain: dict[int, np.ndarray], who: str) -> None:
    assert ink(revealed[0]) == 0, who
    for k in SHOWN[1:3]:
        assert 0 < ink(revealed[k]) < 0.9 * ink(plain[k]), (who, k)
    for k in SHOWN[3:]:
        assert np.abs(revealed[k] - plain[k]).max() <= 1, (who, k)


@pytest.mark.parametrize("player", ["rlottie", "thorvg"])
def test_lottie_trim_paths_draw_the_strokes_on(animation, tmp_path: Path, player: str) -> None:
    shown = {}
    for name, options in (("revealed", REVEAL), ("plain", {})):
        path = tmp_path / f"{name}.json"
        LottieExporter(LottieExporter.Options(**options)).export(animation, path, FPS)
        shown[name] = (
            rlottie_frames(path, SHOWN)
            if player == "rlottie"
            else thorvg_frames(path, SHOWN, animation.canvas_size)
        )
    check_reveal(shown["revealed"], shown["plain"], player)


def test_svg_dashes_draw_the_strokes_on_in_thorvg(animation, tmp_path: Path) -> None:
    shown = {}
    for name, options in (("revealed", REVEAL), ("plain", {})):
        SvgFramesExporter(SvgFramesExporter.Options(**options)).export(
            animation, tmp_path / name, FPS
        )
        shown[name] = {
            k: thorvg_svg(tmp_path / name / f"frame_{k:05d}.svg", animation.canvas_size)
            for k in SHOWN
        }
    check_reveal(shown["revealed"], shown["plain"], "thorvg svg")


def gif_frames(path: Path) -> list[np.ndarray]:
    image, frames = Image.open(path), []
    for k in range(image.n_frames):
        image.seek(k)
        frames.append(np.asarray(image.convert("L"), dtype=np.float64))
    return frames


def test_the_gif_draws_the_strokes_on(animation, tmp_path: Path) -> None:
    shown = {}
    for name, options in (("revealed", REVEAL), ("plain", {})):
        GifExporter(GifExporter.Options(**options)).export(animation, tmp_path / f"{name}.gif", FPS)
        frames = gif_frames(tmp_path / f"{name}.gif")
        shown[name] = {k: frames[k] for k in SHOWN}
    check_reveal(shown["revealed"], shown["plain"], "gif")
