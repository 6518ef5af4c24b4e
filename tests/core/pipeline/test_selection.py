"""Resolving a run's settings as a library call (dmt_core.pipeline.settings.selection), and the
defaults it states once."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from dmt_core.errors import OptionError, UnknownPluginError
from dmt_core.pipeline import Plugins
from dmt_core.pipeline.settings.run_config import (
    DEFAULT_WEIGHTS,
    OutputSettings,
    RunConfig,
    resolve_device,
)
from dmt_core.pipeline.settings.selection import Layer, MaskInput, resolve, run_layers


def test_resolve_from_plain_values() -> None:
    given = {
        "tracker": {"name": "flow"},
        "exporter": {"names": ["dmt", "svg"]},
        "run": {"strokes": "8"},
        "output": {"placement": "video"},
    }
    config = {"tracker": {"name": "lk", "points": 99}, "run": {"strokes": 4, "seed": 3}}
    chosen = resolve(run_layers(given, config))
    plugins = chosen.create_plugins(frame_count=1)
    assert plugins.tracker.name == "flow"  # given wins; lk's points stay with lk
    assert [e.name for e in plugins.exporters] == ["dmt", "svg"]
    assert (chosen.config.strokes, chosen.config.seed) == (8, 3)
    assert chosen.output == OutputSettings(placement="video")
    assert plugins.masker.name == "auto"
    assert set(plugins.losses) == set(DEFAULT_WEIGHTS)


def test_resolve_refuses_what_it_does_not_know() -> None:
    with pytest.raises(OptionError, match="unknown table \\[trackr\\]"):
        resolve(run_layers({"trackr": {"name": "flow"}}))
    with pytest.raises(UnknownPluginError, match="unknown tracker 'typo'"):
        resolve(run_layers({"tracker": {"name": "typo"}}))
    with pytest.raises(OptionError, match="has no option 'pointz'"):
        resolve(run_layers({"tracker": {"pointz": 3}}))
    with pytest.raises(UnknownPluginError, match="unknown loss 'beauty'"):
        resolve(run_layers({"run": {"weights": {"beauty": 1}}}))


def test_an_error_says_which_layer_table_and_key() -> None:
    """Each layer is converted on its own, so a bad value names the layer it is in."""
    layers = run_layers({"run": {"strokes": 4}}, {"output": {"checkpoint_every": 0}}, "config 'a'")
    with pytest.raises(OptionError) as caught:
        resolve(layers)
    error = caught.value
    assert (error.source, error.table, error.key) == ("config 'a'", "output", "checkpoint_every")
    assert error.located().startswith("config 'a' [output]: ")
    with pytest.raises(OptionError) as caught:
        resolve(
            [
                Layer("file", {"tracker": {"points": 5}}, False),
                Layer("me", {"tracker": {"points": "x"}}),
            ]
        )
    assert (caught.value.source, caught.value.table, caught.value.key) == (
        "me",
        "tracker",
        "points",
    )
    # Settings that cannot go together: the file's own, or the layers' together.
    loop = {"run": {"loop": True, "basis": "bspline"}}
    with pytest.raises(OptionError, match="loop needs the periodic basis") as caught:
        resolve(run_layers({"run": {"strokes": 4}}, loop, "config 'a'"))
    assert caught.value.source == "config 'a'"
    with pytest.raises(OptionError) as caught:
        resolve(run_layers({"run": {"basis": "bspline"}}, {"run": {"loop": True}}, "config 'a'"))
    assert caught.value.source is None and caught.value.table == "run"


def test_masks_choose_the_masker_for_the_clip_s_frame_count(tmp_path: Path) -> None:
    """A folder with every frame's mask is read as it is; one with some frames' is propagated;
    a chosen masker that takes no keyframes is refused with them."""
    import cv2
    import numpy as np

    for index in range(3):
        cv2.imwrite(str(tmp_path / f"{index:05d}.png"), np.zeros((4, 4), np.uint8))
    selection = resolve(run_layers({}), MaskInput(folder=tmp_path))
    assert "masker" not in selection.plugins.choices  # until the frame count is known
    assert selection.create_plugins(3).masker.name == "files"
    assert selection.create_plugins(5).masker.name == "propagate"
    refused = resolve(run_layers({"masker": {"name": "none"}}), MaskInput(folder=tmp_path))
    with pytest.raises(OptionError, match="cannot be combined with --masker none"):
        refused.create_plugins(3)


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
    """One default each: run()'s settings, the checkpoint interval and the placements are the
    ones OutputSettings declares."""
    import inspect
    import typing

    from dmt_core.data.placement import PLACEMENTS
    from dmt_core.pipeline.runner import run

    assert inspect.signature(run).parameters["settings"].default == OutputSettings()
    hints = typing.get_type_hints(OutputSettings)
    assert typing.get_args(hints["placement"]) == PLACEMENTS


def test_shorthand_flags_mean_the_same_on_the_command_line_and_in_a_manifest() -> None:
    """--no-consistency is --weight consistency=0 and --no-motion-map is --motion-weight 0,
    added where the flag is given, whichever way the options arrive (a manifest's
    motion-weight beside no-motion-map once raised a TypeError)."""
    from dmt_cli.run_cmd import resolved, run_command
    from dmt_core.pipeline.settings.vocabulary import run_values

    words = [
        "--weight",
        "semantic=2",
        "--no-consistency",
        "--motion-weight",
        "0.5",
        "--no-motion-map",
    ]
    context = run_command.make_context("run", ["VIDEO", "-o", "OUT", *words])
    params = dict(context.params)
    for own in ("video_path", "output", "mask", "masks", "quiet"):  # run_command's own
        params.pop(own)
    from_cli = resolved(params, MaskInput()).config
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


def test_a_run_converts_each_layer_once_and_constructs_its_settings_once(
    tmp_path: Path, monkeypatch
) -> None:
    """A whole ``dmt run`` with a config file (options read, checked, the pipeline run)
    converts each layer's values once per table and plugin, and constructs one RunConfig, one
    OutputSettings and each plugin's options once."""
    from click.testing import CliRunner

    from dmt_cli.main import cli
    from dmt_core.pipeline.settings import selection
    from dmt_core.testing import samples

    built: list[str] = []
    after = RunConfig.__post_init__
    monkeypatch.setattr(RunConfig, "__post_init__", lambda self: (built.append("run"), after(self)))
    init = OutputSettings.__init__

    def counted(self, *args, **kwargs) -> None:
        built.append("output")
        init(self, *args, **kwargs)

    monkeypatch.setattr(OutputSettings, "__init__", counted)
    converted: list[str] = []
    constructed: list[str] = []
    convert, construct = selection.convert_options, selection.construct_options

    def counted_convert(options_cls, values, owner, *args):
        converted.append(owner)
        return convert(options_cls, values, owner, *args)

    def counted_construct(options_cls, values, owner):
        constructed.append(owner)
        return construct(options_cls, values, owner)

    monkeypatch.setattr(selection, "convert_options", counted_convert)
    monkeypatch.setattr(selection, "construct_options", counted_construct)
    frames, masks = samples.write_demo_clip(tmp_path / "clip", frames=6, size=48)
    config = tmp_path / "run.toml"
    config.write_text("[run]\nseed = 2\n[tracker]\npoints = 50\n")
    small = ["--iterations", "2", "--strokes", "3", "--size", "32", "--exporter", "dmt", "-q"]
    command = ["run", str(frames), "--masks", str(masks), "-o", str(tmp_path / "out")]
    done = CliRunner().invoke(cli, [*command, "--config", str(config), *small])
    assert done.exit_code == 0, done.output
    assert sorted(built) == ["output", "run"]
    # Two layers (the file, the command line; the masks' joins the masker's), each once.
    assert converted.count("RunConfig") == converted.count("output settings") == 2
    assert converted.count("tracker 'lk'") == converted.count("exporter 'dmt'") == 2
    assert converted.count("masker 'files'") == 3
    assert sorted(constructed) == sorted(set(constructed)), constructed
    assert {"RunConfig", "output settings", "tracker 'lk'", "masker 'files'"} <= set(constructed)
    record = (tmp_path / "out" / "run.json").read_text()
    assert '"seed": 2' in record and '"points": "50"' in record
