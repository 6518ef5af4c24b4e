"""Keyframes fitted to the motion: the Lottie and animated-SVG files, read back by their own
interpolation (dmt_plugins.exporters.playback), stay within the tolerance at every output frame,
with far fewer keyframes than frames; tolerance 0 is a keyframe every frame."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from dmt_core import SketchAnimation
from dmt_core.testing import samples
from dmt_plugins.exporters.frame_based import sample
from dmt_plugins.exporters.keyframes import Easing, Written, fit_keyframes
from dmt_plugins.exporters.lottie import LottieExporter
from dmt_plugins.exporters.playback import play_lottie, play_svg
from dmt_plugins.exporters.svg import AnimatedSvgExporter

FPS = 24


@pytest.fixture(scope="module")
def curvy() -> SketchAnimation:
    """Sixteen strokes on curved, uneven paths (degree 10) with widths that change."""
    base = samples.sample_animation(strokes=16, degree=10, canvas_size=(224, 224), duration=3.0)
    rng = np.random.default_rng(7)
    wiggle = rng.normal(0, 12, base.coefficients.shape).astype(base.coefficients.dtype)
    widths = np.linspace(1.0, 4.0, 30)[:, None] * np.ones((1, 16), dtype=np.float32)
    return dataclasses.replace(base, coefficients=base.coefficients + wiggle, widths=widths)


def played_error(played, animation: SketchAnimation) -> tuple[float, float]:
    exact = sample(animation, FPS)
    points = np.linalg.norm(played.points - exact.points, axis=-1).max()
    return float(points), float(np.abs(played.widths - exact.widths).max())


def lottie_keyframes(path: Path) -> int:
    layers = json.loads(path.read_text())["layers"]
    groups = [shape for layer in layers if layer["ty"] == 4 for shape in layer["shapes"]]
    return sum(len(group["it"][0]["ks"]["k"]) for group in groups)


def export_within(exporter, play, path: Path, animation, tolerance: float) -> None:
    """Export at ``tolerance``; the file, played back, is within it and above half of it."""
    exporter(exporter.Options(tolerance=tolerance)).export(animation, path, FPS)
    points, widths = played_error(play(path), animation)
    assert points <= tolerance and widths <= tolerance, (points, widths)
    assert points > 0.5 * tolerance  # the file interpolates: the reader sees it, not the truth


@pytest.mark.parametrize("tolerance", [0.1, 0.25, 1.0])
def test_lottie_plays_within_the_tolerance(curvy, tmp_path: Path, tolerance: float) -> None:
    export_within(LottieExporter, play_lottie, tmp_path / "a.json", curvy, tolerance)
    frames = sample(curvy, FPS).frames
    assert lottie_keyframes(tmp_path / "a.json") < 0.6 * frames * 16


@pytest.mark.parametrize("tolerance", [0.1, 0.25, 1.0])
def test_animated_svg_plays_within_the_tolerance(curvy, tmp_path: Path, tolerance: float) -> None:
    path = tmp_path / "a.svg"
    export_within(AnimatedSvgExporter, play_svg, path, curvy, tolerance)
    text = path.read_text()
    assert 'calcMode="spline"' in text and 'calcMode="discrete"' not in text
    handles = [
        float(v)
        for group in re.findall(r'keySplines="([^"]+)"', text)
        for v in re.split(r"[ ;]", group)
    ]
    assert handles and min(handles) >= 0 and max(handles) <= 1  # SMIL's rule


def test_tolerance_zero_is_a_keyframe_every_frame(curvy, tmp_path: Path) -> None:
    frames = sample(curvy, FPS).frames
    LottieExporter(LottieExporter.Options(tolerance=0)).export(curvy, tmp_path / "a.json", FPS)
    assert lottie_keyframes(tmp_path / "a.json") == frames * 16
    AnimatedSvgExporter(AnimatedSvgExporter.Options(tolerance=0)).export(
        curvy, tmp_path / "a.svg", FPS
    )
    text = (tmp_path / "a.svg").read_text()
    assert 'calcMode="spline"' not in text
    assert len(re.search(r'keyTimes="([^"]+)"', text).group(1).split(";")) == frames
    points, _ = played_error(play_svg(tmp_path / "a.svg"), curvy)
    assert points <= 0.01  # rounding to 2 decimals only


def test_more_tolerance_fewer_keyframes_and_higher_rates_no_more(curvy, tmp_path: Path) -> None:
    counts = []
    for tolerance in (0.1, 0.25, 1.0):
        path = tmp_path / f"{tolerance}.json"
        LottieExporter(LottieExporter.Options(tolerance=tolerance)).export(curvy, path, FPS)
        counts.append(lottie_keyframes(path))
    assert counts[0] > counts[1] > counts[2], counts
    LottieExporter().export(curvy, tmp_path / "60.json", 60)
    assert lottie_keyframes(tmp_path / "60.json") <= 1.1 * counts[1]  # follows motion, not rate


def test_a_fit_is_checked_as_written(tmp_path: Path) -> None:
    """A straight move at constant speed needs two keyframes; a move that reverses needs one
    where it turns; rounding to 0 decimals is more than a 0.25 px tolerance: every frame."""
    u = np.linspace(0, 1, 25)[:, None, None]
    straight = np.concatenate([u * 100, u * 50], axis=-1)  # (25, 1, 2)
    assert fit_keyframes(straight, 0.25, Written(2)).frames == (0, 24)
    there_and_back = np.concatenate([np.sin(np.pi * u) * 100, 0 * u], axis=-1)
    assert 12 in fit_keyframes(there_and_back, 0.25, Written(2)).frames
    assert len(fit_keyframes(straight + 0.3, 0.25, Written(0)).frames) == 25


def test_easing_progress_is_the_curve() -> None:
    """The general Bezier easing, against points of the curve itself."""
    easing = Easing(0.42, 0.0, 0.58, 1.0)  # CSS ease-in-out
    t = np.linspace(0, 1, 11)
    x = 3 * t * (1 - t) ** 2 * 0.42 + 3 * t**2 * (1 - t) * 0.58 + t**3
    y = 3 * t**2 * (1 - t) + t**3
    np.testing.assert_allclose(easing.progress(x), y, atol=1e-8)
