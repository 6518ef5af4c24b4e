"""One frame range, one pixel frame, one configuration: the commands agree about them.

Round trips between ``dmt track``, ``dmt run`` and ``dmt eval`` with and without a frame range,
a run's own tracks read back by ``dmt eval``, decodes counted, the pipeline used as a library,
every RunConfig field reachable from the command line and a config file, resumes refused when
anything that decides the result changed.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.config_options import option_names
from dmt_cli.main import cli
from dmt_core import FrameRange, Tracks, Video
from dmt_core.pipeline import Plugins, RunConfig, run
from dmt_core.pipeline.settings.run_config import DEFAULT_WEIGHTS
from dmt_core.testing import samples
from dmt_core.testing.inputs import CountingVideo

FAST = ["--iterations", "3", "--strokes", "4", "--size", "48", "-q"]


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return samples.write_demo_clip(tmp_path_factory.mktemp("clip"), frames=12, size=80)


def dmt(*args: object):
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result


def evaluate_json(animation: Path, frames: Path, tracks: Path) -> dict:
    output = dmt("eval", animation, "--video", frames, "--tracks", tracks, "--no-encoder", "--json")
    return json.loads(output.output)


@pytest.mark.parametrize("span", [None, "3:11"])
def test_track_then_run_then_eval(clip, tmp_path: Path, span: str | None) -> None:
    frames, masks = clip
    ranged = [] if span is None else ["--frames", span]
    dmt("track", frames, "--masks", masks, "-o", tmp_path / "t.npz", *ranged, "-q")
    tracks = Tracks.load(tmp_path / "t.npz")
    assert tracks.first_frame == (0 if span is None else 3)
    assert tracks.num_frames == (12 if span is None else 8) and not tracks.in_canvas
    out = tmp_path / "out"
    dmt("run", frames, "--masks", masks, "--tracks", tmp_path / "t.npz", *ranged, "-o", out, *FAST)
    record = json.loads((out / "run.json").read_text())
    assert record["frames"]["video_indices"] == list(range(12) if span is None else range(3, 11))
    scores = evaluate_json(out / "animation.dmt", frames, tmp_path / "t.npz")
    assert np.isfinite(scores["track_error"]) and np.isfinite(scores["flicker_compensated"])


def test_a_runs_own_tracks_evaluate_with_a_finite_error(clip, tmp_path: Path) -> None:
    frames, masks = clip
    out = tmp_path / "out"
    dmt("run", frames, "--masks", masks, "--frames", "2:12", "--stride", "2", "-o", out, *FAST)
    own = Tracks.load(out / "tracks.npz")
    assert own.in_canvas and (own.first_frame, own.frame_step, own.num_frames) == (2, 2, 5)
    scores = evaluate_json(out / "animation.dmt", frames, out / "tracks.npz")
    assert np.isfinite(scores["track_error"])
    # Read back into video pixels, the run's tracks agree with the tracker's own.
    dmt("track", frames, "--masks", masks, "--frames", "2:12", "-o", tmp_path / "t.npz", "-q")
    tracked = Tracks.load(tmp_path / "t.npz")
    mine, seen = own.video_positions(own.video_frames, (80, 80))
    theirs, _ = tracked.video_positions(own.video_frames, (80, 80))
    assert np.abs(mine - theirs)[seen].max() < 1e-3


def test_tracks_of_other_frames_are_refused_in_one_line(clip, tmp_path: Path) -> None:
    frames, _ = clip
    dmt("track", frames, "-o", tmp_path / "t.npz", "--frames", "5:9", "-q")
    result = CliRunner().invoke(
        cli,
        [
            "run",
            str(frames),
            "--tracks",
            str(tmp_path / "t.npz"),
            "-o",
            str(tmp_path / "out"),
            *FAST,
        ],
    )
    assert result.exit_code == 1
    assert "cover video frames 5-8 but frame 0 is needed" in result.output
    assert not (tmp_path / "out").exists()


def test_a_range_decodes_only_its_frames(tmp_path: Path) -> None:
    """Tracking and masking 20 frames of a 200-frame clip decode about 20 frames, not 200."""
    folder, _ = samples.write_demo_clip(tmp_path / "long", frames=200, size=48)
    video = CountingVideo(Video.open(folder, fps=8))
    plugins = Plugins.create(exporters=())
    config = RunConfig(frames=FrameRange(100, 120), iterations=1, strokes=2, size=32)
    run(video, tmp_path / "out", plugins, config)
    decoded = set(video.decoded)
    assert decoded == set(range(100, 120)), sorted(decoded)


def test_the_pipeline_is_a_library(clip, tmp_path: Path) -> None:
    """docs/architecture.md's example, with public names only."""
    frames, _ = clip
    plugins = Plugins.create(exporters=("svg",), tracker="lk")
    config = RunConfig(iterations=2, strokes=3, size=48, frames=FrameRange(0, 6))
    result = run(Video.open(frames, fps=8), tmp_path / "lib", plugins, config)
    assert [p.name for p in result.outputs] == ["animation.dmt", "sketch.svg"]
    assert result.animation.num_strokes == 3 and len(result.record["losses"]) == 2


def test_every_run_config_field_reaches_the_command_line_and_the_config_file(tmp_path) -> None:
    help_text = CliRunner().invoke(cli, ["run", "--help"], terminal_width=200).output
    fields = dataclasses.fields(RunConfig)
    missing = [f.name for f in fields if option_names(RunConfig)[f.name] not in help_text]
    assert not missing, f"RunConfig fields without a dmt run option: {missing}"
    # A [run] table may set each field; every value here differs from its default.
    values = {
        "strokes": 3,
        "iterations": 2,
        "learning_rate": 0.5,
        "degree": 2,
        "basis": "bspline",
        "size": 40,
        "crop": "none",
        "frames": "1:9",
        "stride": 2,
        "fps": 6.0,
        "batch_frames": 3,
        "chunk_frames": 1,
        "weights": {"consistency": 0.0},
        "motion_weight": 0.25,
        "width_max": 2.0,
        "augmentations": 1,
        "cache_targets": False,
        "initialisation": "density",
        "targets": "frames",
        "representation": "per-frame",
        "seed": 3,
        "device": "cpu:0",
        "accept_masks": True,
        "settle": 0.05,
        "rate_decay": 0.5,
        "coarse_size": 96,
        "threads": 2,
        "quality": "draft",
    }
    # loop takes the periodic basis and trajectories, which the values above change: alone.
    assert set(values) | {"loop"} == {f.name for f in fields}, "add the new field to this table"
    config = RunConfig.from_values(values)
    for field in fields:
        if field.name == "loop":
            continue
        default = RunConfig().__getattribute__(field.name)
        assert getattr(config, field.name) != default, f"[run] {field.name} had no effect"
    assert RunConfig.from_values({"loop": True}).loop is not RunConfig().loop


def test_a_run_table_and_the_command_line_layer(clip, tmp_path: Path) -> None:
    frames, masks = clip
    (tmp_path / "c.toml").write_text(
        "[run]\nstrokes = 3\nsize = 48\niterations = 2\nweights = { semantic = 0.5 }\n"
    )
    out = tmp_path / "out"
    dmt(
        "run",
        frames,
        "--masks",
        masks,
        "--config",
        tmp_path / "c.toml",
        "--strokes",
        2,
        "--weight",
        "consistency=1",
        "-o",
        out,
        "-q",
    )
    config = json.loads((out / "run.json").read_text())["config"]
    assert (config["strokes"], config["size"], config["iterations"]) == (2, 48, 2)
    assert config["weights"] == {**DEFAULT_WEIGHTS, "semantic": 0.5, "consistency": 1.0}
    bad = tmp_path / "bad.toml"
    bad.write_text("[run]\nstrokes = 0\n")
    result = CliRunner().invoke(
        cli, ["run", str(frames), "--config", str(bad), "-o", str(tmp_path / "x"), "-q"]
    )
    assert result.exit_code == 2 and "[run]" in result.output and "'strokes'" in result.output


@pytest.mark.parametrize(
    ("change", "differs"),
    [
        (["-O", "encoder.scales=1,2"], "plugins.encoder.options.scales"),
        (["--encoder", "clip-onnx"], None),  # refused earlier: clip-onnx needs its model
        (["-O", "tracker.points=300"], "plugins.tracker.options.points"),
        (["--weight", "consistency=0"], "plugins.losses.consistency"),  # a loss dropped
    ],
)
def test_resume_refuses_a_run_made_otherwise(clip, tmp_path: Path, change, differs) -> None:
    frames, masks = clip
    out = tmp_path / "out"
    base = [
        "run",
        str(frames),
        "--masks",
        str(masks),
        "-o",
        str(out),
        *FAST,
        "--checkpoint-every",
        "1",
    ]
    assert CliRunner().invoke(cli, base).exit_code == 0
    result = CliRunner().invoke(cli, [*base, "--resume", *change])
    assert result.exit_code != 0, result.output
    if differs:
        assert "was made otherwise" in result.output and differs in result.output, result.output
    assert CliRunner().invoke(cli, [*base, "--resume"]).exit_code == 0


def test_resume_takes_the_settings_a_run_may_change(clip, tmp_path: Path) -> None:
    frames, masks = clip
    out = tmp_path / "out"
    base = [
        "run",
        str(frames),
        "--masks",
        str(masks),
        "-o",
        str(out),
        *FAST,
        "--checkpoint-every",
        "1",
    ]
    assert CliRunner().invoke(cli, base).exit_code == 0
    changed = ["--weight", "semantic=0.3", "--lr", "0.5", "--chunk-frames", "1"]
    result = CliRunner().invoke(cli, [*base, "--resume", *changed])
    assert result.exit_code == 0, result.output
    config = json.loads((out / "run.json").read_text())["config"]
    assert (config["weights"]["semantic"], config["learning_rate"]) == (0.3, 0.5)


def test_resume_refuses_other_tracks(clip, tmp_path: Path) -> None:
    frames, masks = clip
    dmt("track", frames, "-O", "tracker.seed=1", "-o", tmp_path / "t.npz", "-q")
    out = tmp_path / "out"
    base = [
        "run",
        str(frames),
        "--masks",
        str(masks),
        "-o",
        str(out),
        *FAST,
        "--checkpoint-every",
        "1",
    ]
    assert CliRunner().invoke(cli, base).exit_code == 0
    result = CliRunner().invoke(cli, [*base, "--resume", "--tracks", str(tmp_path / "t.npz")])
    assert result.exit_code == 1 and "tracks:" in result.output, result.output
