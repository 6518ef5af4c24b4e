"""Seamless loops (``--loop``): the periodic basis, the cycle found in the tracks, a looped run
scored at its seam, and its Lottie and SVG played through the seam by independent players."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import SketchAnimation
from dmt_core.motion.bases import basis_matrix
from dmt_core.motion.trajectory import fit
from dmt_core.pipeline.canvas.cycle import find_cycle
from dmt_core.pipeline.settings.run_config import LONG_CLIP_FRAMES, RunConfig
from dmt_core.testing import samples
from dmt_plugins.exporters.frame_based import sample
from dmt_plugins.exporters.lottie import LottieExporter
from dmt_plugins.exporters.svg import AnimatedSvgExporter
from tests.plugins.exporters.test_exporters import iou, skia_frame
from tests.plugins.exporters.test_players import rlottie_frames, thorvg_frames

PERIOD = 14
FAST = ["--iterations", "15", "--strokes", "6", "--size", "64", "--fps", "10", "-q"]


def run(*args: object):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.mark.parametrize("count", [1, 2, 3, 5, 12])
def test_the_periodic_basis_closes_with_its_velocity_and_sums_to_one(count: int) -> None:
    t = torch.linspace(0, 1, 201, dtype=torch.float64)
    values = basis_matrix(t, count, "periodic")
    velocity = basis_matrix(t, count, "periodic", derivative=True)
    assert torch.allclose(values.sum(-1), torch.ones(201, dtype=torch.float64))
    assert (values >= 0).all()
    assert torch.allclose(values[0], values[-1]) and torch.allclose(velocity[0], velocity[-1])
    h = 1e-6
    numeric = (
        basis_matrix(t[1:-1] + h, count, "periodic") - basis_matrix(t[1:-1] - h, count, "periodic")
    ) / (2 * h)
    assert torch.allclose(numeric, velocity[1:-1], atol=1e-5)


def test_a_periodic_fit_follows_a_loop_and_closes_exactly() -> None:
    t = torch.linspace(0, 1, 41, dtype=torch.float64)
    circle = torch.stack(
        [30 + 10 * torch.cos(2 * np.pi * t), 20 + 10 * torch.sin(2 * np.pi * t)], -1
    )
    for method in ("default", "interp"):
        coefficients = fit(t, circle[None], 10, method=method, basis="periodic")
        curve = torch.einsum("ti,nic->ntc", basis_matrix(t, 11, "periodic"), coefficients)
        assert (curve - circle).norm(dim=-1).max() < 0.2, method
        assert torch.allclose(curve[:, 0], curve[:, -1])


def circling(frames: int, period: int) -> tuple[np.ndarray, np.ndarray]:
    phase = 2 * np.pi * np.arange(frames) / period
    offsets = np.random.default_rng(0).uniform(-5, 5, (1, 30, 2))
    centre = np.stack([50 + 12 * np.cos(phase), 40 + 12 * np.sin(phase)], -1)[:, None]
    return centre + offsets, np.ones((frames, 30), bool)


def test_the_cycle_is_the_latest_return_to_the_first_pose() -> None:
    cycle = find_cycle(*circling(20, PERIOD))
    assert (cycle.found, cycle.end) == (True, PERIOD) and cycle.gap < 1e-6
    twice = find_cycle(*circling(31, PERIOD))  # two periods and a bit: both of them
    assert twice.end == 2 * PERIOD
    drifting = np.linspace(0, 40, 20)[:, None, None] * np.ones((1, 30, 2))
    straight = find_cycle(drifting, np.ones((20, 30), bool))
    assert (straight.found, straight.end) == (False, 19) and straight.gap > 5
    assert "does not return" in straight.describe(np.arange(20))


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"loop": True, "basis": "power"}, "loop needs the periodic basis"),
        ({"loop": True, "crop": "follow"}, "a loop keeps one square canvas"),
        ({"loop": True, "representation": "per-frame"}, "loop needs trajectories"),
    ],
)
def test_a_loop_refuses_what_cannot_loop(values: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        RunConfig(**values)


def test_the_basis_follows_the_clip_length_and_the_loop() -> None:
    assert RunConfig().basis_for(LONG_CLIP_FRAMES - 1) == "bernstein"
    assert RunConfig().basis_for(LONG_CLIP_FRAMES) == "bspline"
    assert RunConfig(basis="power").basis_for(10 * LONG_CLIP_FRAMES) == "power"
    looped = RunConfig(loop=True)
    assert looped.basis == "periodic" and RunConfig(basis="periodic").loop
    assert RunConfig.from_values(looped.as_dict()) == looped


@pytest.fixture(scope="module")
def looped_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("loop")
    frames, masks = samples.write_loop_clip(root / "clip", frames=20, period=PERIOD)
    runs = {}
    for name, extra in (("loop", ["--loop"]), ("plain", [])):
        out = root / name
        result = run(
            "run",
            frames,
            "--masks",
            masks,
            "-o",
            out,
            *FAST,
            *extra,
            "--exporter",
            "lottie",
            "--exporter",
            "svg",
        )
        assert result.exit_code == 0, result.output
        runs[name] = out
    runs["frames"], runs["masks"] = frames, masks
    return runs


def seam_of(looped_runs: dict[str, Path], name: str) -> float:
    frames, masks = looped_runs["frames"], looped_runs["masks"]
    result = run(
        "eval",
        looped_runs[name] / "animation.dmt",
        "--video",
        frames,
        "--fps",
        10,
        "--masks",
        masks,
        "--json",
    )
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)["seam_ratio"]


def test_a_looped_run_plays_its_cycle_with_no_jump_at_the_seam(looped_runs) -> None:
    record = json.loads((looped_runs["loop"] / "run.json").read_text())
    notes = [n["message"] for n in record["notes"]]
    assert any(f"loop: frames 0-{PERIOD - 1}, {PERIOD} frames" in n for n in notes)
    assert record["config"]["basis"] == "periodic" and record["config"]["loop"] is True
    animation = SketchAnimation.load(looped_runs["loop"] / "animation.dmt")
    assert animation.loops and animation.num_frames_at(animation.fps) == PERIOD
    assert record["frames"]["video_indices"] == list(range(PERIOD))
    assert seam_of(looped_runs, "loop") <= 1.5
    # The same clip without --loop ends elsewhere in its circle: a player looping it jumps.
    assert seam_of(looped_runs, "plain") > 3


def test_the_lottie_ends_at_op_on_its_first_frame(looped_runs) -> None:
    lottie = json.loads((looped_runs["loop"] / "sketch.json").read_text())
    assert lottie["op"] == PERIOD
    for layer in lottie["layers"][1:]:
        keys = layer["shapes"][0]["it"][0]["ks"]["k"]
        assert keys[-1]["t"] == PERIOD and keys[-1]["s"] == keys[0]["s"]


def test_the_svg_reaches_its_first_frame_at_the_end_of_its_loop(looped_runs) -> None:
    text = (looped_runs["loop"] / "sketch.svg").read_text()
    animations = re.findall(r'attributeName="d" ([^/]*)/>', text)
    assert animations
    for found in animations:
        times = re.search(r'keyTimes="([^"]*)"', found).group(1).split(";")
        values = re.search(r'values="([^"]*)"', found).group(1).split(";")
        assert 'repeatCount="indefinite"' in found and times[-1] == "1"
        assert values[-1] == values[0] and len(values) == len(times)


@pytest.fixture(scope="module")
def looped_lottie(tmp_path_factory: pytest.TempPathFactory):
    """The sample loop (8 strokes, 3-5 px), its Lottie at the default tolerance."""
    animation = samples.loop_animation()
    path = tmp_path_factory.mktemp("looped") / "a.json"
    LottieExporter().export(animation, path, 10)
    return path, animation


def seam_changes(shown: dict[int, np.ndarray], count: int) -> tuple[float, float]:
    """How much the picture changes from the last frame to the first (1 - IoU of the ink),
    and the median change between neighbouring frames."""
    steps = [1 - iou(shown[k], shown[k + 1]) for k in range(count - 1)]
    return 1 - iou(shown[count - 1], shown[0]), float(np.median(steps))


@pytest.mark.parametrize("player", ["rlottie", "thorvg"])
def test_players_loop_the_lottie_without_a_jump(looped_lottie, player: str) -> None:
    path, animation = looped_lottie
    count = animation.num_frames_at(10)
    frames = tuple(range(count))
    shown = (
        rlottie_frames(path, frames)
        if player == "rlottie"
        else thorvg_frames(path, frames, animation.canvas_size)
    )
    sampled = sample(animation, 10)
    for k in (0, count - 1):
        truth = skia_frame(sampled.points[k], sampled.widths[k], animation.canvas_size)
        assert iou(shown[k], truth) >= 0.95, (player, k)
    seam, typical = seam_changes(shown, count)
    assert seam <= 1.5 * typical, (player, seam, typical)


def test_an_svg_loop_eases_into_its_first_frame(looped_lottie, tmp_path: Path) -> None:
    """Our SMIL reader between the last frame and the restart: on the way to frame 0, not the
    last frame held (the browser test plays the same file in Chromium)."""
    from dmt_plugins.exporters.playback import play_svg

    _, animation = looped_lottie
    path = tmp_path / "a.svg"
    AnimatedSvgExporter().export(animation, path, 10)
    played = play_svg(path, np.array([0.95]))  # between frame 9 (t = 0.9) and the restart
    exact, held = animation.control_points(np.array([0.95, 0.9]))
    error = np.linalg.norm(played.points[0] - exact, axis=-1).max()
    assert error < 0.5 * np.linalg.norm(held - exact, axis=-1).max()
