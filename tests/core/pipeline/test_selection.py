"""Plugin selection as a library call (dmt_core.pipeline.selection), and the defaults it
states once."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from dmt_core.errors import OptionError, UnknownPluginError
from dmt_core.pipeline import Plugins
from dmt_core.pipeline.selection import Choices, select
from dmt_core.pipeline.settings import DEFAULT_WEIGHTS, OutputSettings, RunConfig, resolve_device


def test_select_from_plain_values() -> None:
    chosen = select(
        {
            "tracker": {"name": "flow"},
            "exporter": {"names": ["dmt", "svg"]},
            "run": {"strokes": "8"},
            "output": {"placement": "video"},
        },
        {"tracker": {"name": "lk", "points": 99}, "run": {"strokes": 4, "seed": 3}},
    )
    assert chosen.plugins.tracker.name == "flow"  # given wins; lk's points stay with lk
    assert [e.name for e in chosen.plugins.exporters] == ["dmt", "svg"]
    assert (chosen.config.strokes, chosen.config.seed) == (8, 3)
    assert chosen.output == OutputSettings(placement="video")
    assert chosen.plugins.masker.name == "auto"
    assert set(chosen.plugins.losses) == set(DEFAULT_WEIGHTS)


def test_select_refuses_what_it_does_not_know() -> None:
    with pytest.raises(OptionError, match="unknown table \\[trackr\\]"):
        select({"trackr": {"name": "flow"}})
    with pytest.raises(UnknownPluginError, match="unknown tracker 'typo'"):
        select({"tracker": {"name": "typo"}})
    with pytest.raises(OptionError, match="has no option 'pointz'"):
        select({"tracker": {"pointz": 3}})
    with pytest.raises(OptionError, match="config \\[output\\]"):
        select(config={"output": {"checkpoint_every": 0}})


def test_plugins_create_refuses_unknown_keywords() -> None:
    with pytest.raises(OptionError, match=r"'trackr'.*chooses tracker, masker"):
        Plugins.create(trackr="flow")


def test_device_auto_is_resolved_and_recorded() -> None:
    assert RunConfig().device == resolve_device() == ("cuda" if _cuda() else "cpu")
    assert RunConfig().as_dict()["device"] in ("cpu", "cuda")
    assert RunConfig(device="cpu").device == "cpu"


def _cuda() -> bool:
    import torch

    return torch.cuda.is_available()


def test_ffmpeg_log_lines_stay_out_of_the_error(tmp_path: Path) -> None:
    """A damaged mp4 gets dmt's one line on stderr, not FFmpeg's ``moov atom not found``."""
    import cv2
    import numpy as np

    good = tmp_path / "good.mp4"
    writer = cv2.VideoWriter(str(good), cv2.VideoWriter_fourcc(*"mp4v"), 8, (32, 32))
    for _ in range(4):
        writer.write(np.zeros((32, 32, 3), np.uint8))
    writer.release()
    damaged = tmp_path / "damaged.mp4"
    damaged.write_bytes(good.read_bytes()[:200])
    command = [
        sys.executable,
        "-m",
        "dmt_cli",
        "track",
        str(damaged),
        "-o",
        str(tmp_path / "t.npz"),
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    assert lines[0].startswith("Error:") and "damaged.mp4" in lines[0]


def test_output_settings_defaults_are_the_pipeline_s() -> None:
    """One default each: run()'s keywords, the checkpoint interval and the placements are the
    ones OutputSettings declares."""
    import inspect
    import typing

    from dmt_core.pipeline.placement import PLACEMENTS
    from dmt_core.pipeline.runner import run

    defaults = OutputSettings()
    keywords = inspect.signature(run).parameters
    for name, value in defaults.run_arguments().items():
        assert keywords[name].default == value, name
    hints = typing.get_type_hints(OutputSettings)
    assert typing.get_args(hints["placement"]) == PLACEMENTS


def test_shorthand_flags_mean_the_same_on_the_command_line_and_in_a_manifest() -> None:
    """--no-consistency is --weight consistency=0 and --no-motion-map is --motion-weight 0,
    added where the flag is given, whichever way the options arrive (a manifest's
    motion-weight beside no-motion-map once raised a TypeError)."""
    from dmt_cli.run_cmd import run_command, selected
    from dmt_core.pipeline.settings import run_values

    words = [
        "--weight",
        "semantic=2",
        "--no-consistency",
        "--motion-weight",
        "0.5",
        "--no-motion-map",
    ]
    context = run_command.make_context("run", ["VIDEO", "-o", "OUT", *words])
    from_cli = selected(dict(context.params)).run_config()
    manifest = [
        ("weight", ["semantic=2"]),
        ("no-consistency", True),
        ("motion-weight", 0.5),
        ("no-motion-map", True),
    ]
    from_manifest = RunConfig.from_values(run_values(manifest).given["run"])
    for config in (from_cli, from_manifest):
        assert config.weights["consistency"] == 0 and config.weights["semantic"] == 2
        assert config.motion_weight == 0


def test_the_settings_are_built_once_per_layers() -> None:
    """``dmt run`` asks for its settings twice (to name a bad flag first, then to run): the
    second time they are not parsed and checked again, unless a layer changed."""
    choices = Choices.from_values({"run": {"strokes": 5}})
    first = choices.run_config()
    assert choices.run_config() is first and choices.output_settings() is choices.output_settings()
    choices.given_settings["run"]["strokes"] = 6
    assert choices.run_config().strokes == 6


def test_a_run_constructs_its_settings_once(tmp_path: Path, monkeypatch) -> None:
    """A whole ``dmt run`` (options read, checked, the pipeline run) constructs one RunConfig
    from its values and one OutputSettings, and each plugin's options once; the only other
    RunConfig is the run's resolved copy (its basis chosen for the clip's length)."""
    from click.testing import CliRunner

    from dmt_cli.main import cli
    from dmt_core.data import samples

    built: list[str] = []
    after = RunConfig.__post_init__
    monkeypatch.setattr(RunConfig, "__post_init__", lambda self: (built.append("run"), after(self)))
    init = OutputSettings.__init__

    def counted(self, *args, **kwargs) -> None:
        built.append("output")
        init(self, *args, **kwargs)

    monkeypatch.setattr(OutputSettings, "__init__", counted)
    from dmt_core.pipeline import selection

    plugin_options: list[str] = []
    build = selection.build_options

    def counted_options(options_cls, values, owner, *args):
        plugin_options.append(owner)
        return build(options_cls, values, owner, *args)

    monkeypatch.setattr(selection, "build_options", counted_options)
    frames, masks = samples.write_demo_clip(tmp_path / "clip", frames=6, size=48)
    small = ["--iterations", "2", "--strokes", "3", "--size", "32", "--exporter", "dmt", "-q"]
    done = CliRunner().invoke(
        cli, ["run", str(frames), "--masks", str(masks), "-o", str(tmp_path / "out"), *small]
    )
    assert done.exit_code == 0, done.output
    assert sorted(built) == ["output", "run", "run"]
    # Each plugin's options too: checked before the progress display, then reused to create it.
    assert sorted(plugin_options) == sorted(set(plugin_options)), plugin_options
    assert "tracker 'lk'" in plugin_options
