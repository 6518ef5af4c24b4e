"""A size budget (``max_bytes``) and the sticker preset (Telegram's ``.tgs``): the search finds
the most accurate file that fits, fails in one line where none does, and a looped run's sticker
keeps every rule and plays in rlottie (Telegram's own player) and ThorVG."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import SketchAnimation, get_plugin
from dmt_core.errors import InputError, OptionError
from dmt_core.testing import samples
from dmt_plugins.exporters.budget import candidates, error_bound, within_budget
from dmt_plugins.exporters.frame_based import sample
from dmt_plugins.exporters.lottie import LottieExporter, lottie_json
from dmt_plugins.exporters.sticker import (
    MAX_BYTES,
    StickerExporter,
    scaled,
    sticker_problems,
    tgs_bytes,
)
from tests.plugins.exporters.test_exporters import iou, skia_frame

FAST = ["--iterations", "10", "--strokes", "8", "--size", "64", "--fps", "10", "-q"]


def run(*args: object):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_candidates_run_from_the_given_pair_to_the_coarsest() -> None:
    pairs = candidates(0.25, 2)
    assert pairs[0] == (0.25, 2) and pairs[-1] == (4.0, 0)
    bounds = [error_bound(*pair) for pair in pairs]
    assert bounds == sorted(bounds)


def test_the_budget_takes_the_most_accurate_pair_that_fits() -> None:
    animation = samples.loop_animation()

    def write(tolerance: float, precision: int) -> bytes:
        options = LottieExporter.Options(tolerance=tolerance, precision=precision)
        return lottie_json(animation, 30, options).encode()

    full = len(write(0.25, 2))
    budget = int(0.6 * full)
    fitted = within_budget(write, budget, 0.25, 2, "a.json")
    assert len(fitted.data) <= budget < full
    pairs = candidates(0.25, 2)
    before = pairs[pairs.index((fitted.tolerance, fitted.precision)) - 1]
    assert len(write(*before)) > budget  # the next more accurate pair does not fit
    with pytest.raises(InputError, match=r"a.json is \d+ bytes at its smallest .* over the budg"):
        within_budget(write, 200, 0.25, 2, "a.json")


@pytest.fixture(scope="module")
def looped_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sticker")
    frames, masks = samples.write_loop_clip(root / "clip", frames=20, period=14)
    result = run(
        "run",
        frames,
        "--masks",
        masks,
        "-o",
        root / "run",
        *FAST,
        "--loop",
        "--exporter",
        "sticker",
    )
    assert result.exit_code == 0, result.output
    return root / "run"


def test_a_looped_run_makes_a_sticker_telegram_takes(looped_run: Path) -> None:
    data = (looped_run / "sketch.tgs").read_bytes()
    assert sticker_problems(data) == []
    document = json.loads(gzip.decompress(data))
    animation = SketchAnimation.load(looped_run / "animation.dmt")
    assert len(data) <= MAX_BYTES and document["tgs"] == 1
    assert (document["w"], document["h"], document["fr"]) == (512, 512, 60)
    assert document["op"] == animation.num_frames_at(60) == 84  # 14 frames at 10 fps


@pytest.mark.parametrize("player", ["rlottie", "thorvg"])
def test_players_play_the_sticker(looped_run: Path, tmp_path: Path, player: str) -> None:
    from tests.plugins.exporters.test_players import rlottie_frames, thorvg_frames

    animation = scaled(SketchAnimation.load(looped_run / "animation.dmt"), 512)
    lottie = tmp_path / "sticker.json"  # the players read the document inside the gzip
    lottie.write_bytes(gzip.decompress((looped_run / "sketch.tgs").read_bytes()))
    frames = (0, 30, 70)
    shown = (
        rlottie_frames(lottie, frames)
        if player == "rlottie"
        else thorvg_frames(lottie, frames, (512, 512))
    )
    sampled = sample(animation, 60)
    for k in frames:
        truth = skia_frame(sampled.points[k], sampled.widths[k], (512, 512))
        assert iou(shown[k], truth) >= 0.9, (player, k)


def test_what_a_sticker_cannot_be_is_refused(tmp_path: Path) -> None:
    long = samples.sample_animation(duration=3.5, fps=10)
    with pytest.raises(InputError, match="a sticker lasts at most 3 s"):
        StickerExporter().export(long, tmp_path / "a.tgs", 60)
    with pytest.raises(InputError, match="Telegram refuses solid layers"):
        StickerExporter(StickerExporter.Options(background="#ffffff")).validate()
    with pytest.raises(OptionError, match="max_bytes"):
        get_plugin("exporter", "sticker", max_bytes=2 * MAX_BYTES)
    assert not (tmp_path / "a.tgs").exists()


def test_the_rules_check_finds_what_players_refuse() -> None:
    document = {
        "tgs": 1,
        "w": 512,
        "h": 512,
        "fr": 60,
        "ip": 0,
        "op": 240,
        "layers": [
            {"ty": 1, "nm": "page"},
            {
                "ty": 4,
                "nm": "s",
                "ddd": 1,
                "shapes": [{"ty": "gr", "it": [{"ty": "rp"}]}],
                "ks": {"o": {"a": 0, "k": 100, "x": "wiggle(1, 2)"}},
            },
        ],
    }
    found = " | ".join(sticker_problems(tgs_bytes(document)))
    for expected in ("4.00 s", "a solid", "3D", "a repeater", "an expression"):
        assert expected in found, (expected, found)


def test_the_lottie_exporter_keeps_a_budget_from_the_command_line(
    looped_run: Path, tmp_path: Path
) -> None:
    animation = looped_run / "animation.dmt"
    full = tmp_path / "full.json"
    assert run("export", animation, "--exporter", "lottie", "-o", full).exit_code == 0
    budget = int(0.7 * full.stat().st_size)
    small = tmp_path / "small.json"
    result = run(
        "export",
        animation,
        "--exporter",
        "lottie",
        "-O",
        f"exporter.max_bytes={budget}",
        "-o",
        small,
    )
    assert result.exit_code == 0, result.output
    assert small.stat().st_size <= budget
    assert np.isfinite(json.loads(small.read_text())["fr"])
