"""``dmt run`` (a clip to a sketch animation) and ``dmt demo`` (the same on a generated clip).

Their settings are :class:`dmt_core.pipeline.RunConfig`'s fields, one option each (derived in
:mod:`dmt_cli.config_options`), and the ``[run]`` table of ``--config``.
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any

import click

from dmt_cli.config_options import dataclass_options, flag_error
from dmt_cli.file_options import output_option
from dmt_cli.help import GroupedCommand
from dmt_cli.plugin_options import (
    PLUGIN_WORDS,
    command_layers,
    command_line_values,
    mask_input,
    mask_options,
    plugin_options,
    usage_error,
)
from dmt_cli.progress import RichProgress, quiet_option
from dmt_core.errors import OptionError
from dmt_core.pipeline.settings.run_config import (
    OUTPUT_OWNER,
    OWNER,
    RUN_TYPES,
    OutputSettings,
    RunConfig,
)
from dmt_core.pipeline.settings.run_plugins import DEFAULT_EXPORTERS, DEFAULT_PLUGINS
from dmt_core.pipeline.settings.selection import (
    COMMAND_LINE,
    MaskInput,
    RunSelection,
    resolve,
    run_layers,
)
from dmt_core.pipeline.settings.vocabulary import SHORTHANDS, flag_name

PLUGIN_DEFAULTS = {**DEFAULT_PLUGINS, "exporter": ", ".join(DEFAULT_EXPORTERS)}
#: A settings table -> its class and how its errors name it.
SETTINGS = {"run": (RunConfig, OWNER), "output": (OutputSettings, OUTPUT_OWNER)}


#: ``dmt run --help`` in these groups (parameter names); a test holds every option to one.
GROUPS = {
    "Input": ("mask", "masks", "box", "point", "frames", "stride", "fps", "tracks_file"),
    "Plugins": (
        "tracker",
        "masker",
        "encoder",
        "rasterizer",
        "exporter",
        "plugin_option",
        "config_file",
    ),
    "Method": (
        "quality",
        "strokes",
        "iterations",
        "settle",
        "learning_rate",
        "rate_decay",
        "coarse_size",
        "degree",
        "basis",
        "loop",
        "size",
        "crop",
        "weights",
        "no_consistency",
        "initialisation",
        "motion_weight",
        "no_motion_map",
        "targets",
        "width_max",
        "augmentations",
        "representation",
        "seed",
    ),
    "Output": ("output", "fps_out", "placement", "force"),
    "Run control": (
        "device",
        "threads",
        "batch_frames",
        "chunk_frames",
        "cache_targets",
        "resume",
        "checkpoint_every",
        "accept_masks",
        "quiet",
    ),
}

EXAMPLE = (
    "Example: dmt run clip.mp4 --mask first_frame.png -o out/clip --exporter overlay "
    "--exporter lottie"
)


def run_options(function: Any) -> Any:
    """Every RunConfig and OutputSettings field, and the core's shorthand flags."""
    options = [
        click.option(f"--{shorthand.flag}", is_flag=True, help=shorthand.help)
        for shorthand in SHORTHANDS
    ]
    options.append(quiet_option())
    for decorate in reversed(options):
        function = decorate(function)
    return dataclass_options(RunConfig)(dataclass_options(OutputSettings)(function))


def resolved(params: dict[str, Any], masks: MaskInput) -> RunSelection:
    """The command line's options as the core's run selection: read as ``dmt run``'s
    vocabulary (:func:`~dmt_core.pipeline.settings.vocabulary.run_values`, as a batch manifest's
    are), layered over the ``--config`` file and the preset; every mistake named by its flag."""
    values = command_line_values(command_line_options(params), RUN_TYPES)
    config_path = values.paths.get("config")
    try:
        return resolve(command_layers(values.given, config_path, run_layers), masks)
    except OptionError as error:
        if error.source == COMMAND_LINE and error.table in SETTINGS and error.key:
            settings_cls, owner = SETTINGS[error.table]
            raise flag_error(error, settings_cls, owner) from None
        raise usage_error(error, config_path) from None


def command_line_options(params: dict[str, Any]) -> list[tuple[str, Any]]:
    """click's parameters as (long name, value) pairs, those given only (a shorthand's flag
    is given when True; a setting's ``--no-...`` gives False)."""
    return [
        (LONG_NAMES.get(name, name), value)
        for name, value in params.items()
        if value not in (None, ()) and (value is not False or name in NEGATABLE)
    ]


#: click's parameter names that are not the vocabulary's long names.
LONG_NAMES = {
    **PLUGIN_WORDS,
    "config_file": "config",
    "tracks_file": "tracks",
    **{f.name: flag_name(f) for cls in (RunConfig, OutputSettings) for f in fields(cls)},
    **{s.flag.replace("-", "_"): s.flag for s in SHORTHANDS},
}
#: Settings whose False the command line gives (``--no-loop``), unlike a shorthand's flag.
NEGATABLE = {
    f.name for cls in (RunConfig, OutputSettings) for f in fields(cls) if f.type in ("bool", bool)
}


def execute(
    video_path: Path,
    output: Path,
    mask: Path | None,
    masks: Path | None,
    params: dict[str, Any],
) -> None:
    quiet = params.pop("quiet")
    tracks = params.get("tracks_file")
    selection = resolved(params, mask_input(mask, masks))  # every mistake before any input
    from dmt_core.pipeline.runner import run_selection  # imports torch: only when running

    with RichProgress(quiet) as progress:
        result = run_selection(video_path, output, selection, tracks=tracks, progress=progress)
    losses = result.record["losses"]
    last = f"final loss {losses[-1]['total']:.4f}" if losses else "not optimised (0 iterations)"
    frames_used = len(result.record["frames"]["video_indices"])
    click.echo(f"{output}: {selection.config.strokes} strokes x {frames_used} frames, {last}")
    for path in result.outputs:
        click.echo(f"  {path}")


@click.command(
    name="run",
    cls=GroupedCommand,
    groups=GROUPS,
    short_help="Turn a clip into a vector sketch animation.",
    epilog=EXAMPLE,
)
@click.argument("video_path", metavar="VIDEO", type=click.Path(path_type=Path))
@output_option(
    "Output folder: animation.dmt, run.json, tracks.npz and sketch.<suffix> per exporter.",
    "folder",
    "OUTDIR",
)
@mask_options
@click.option(
    "--tracks",
    "tracks_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Use this tracks file (any dmt wrote, covering the frames used) instead of tracking.",
)
@plugin_options(*RUN_TYPES, defaults=PLUGIN_DEFAULTS)
@run_options
def run_command(
    video_path: Path,
    output: Path,
    mask: Path | None,
    masks: Path | None,
    **params: Any,
) -> None:
    """Turn VIDEO (a file or a folder of frames) into a vector sketch animation in OUTDIR.

    The sketch is drawn on a square crop around the object (--size px); --placement video puts
    it in the video's own frame, --exporter overlay draws it over the video. Without --mask or
    --masks the default masker chooses a mask itself and says which."""
    execute(video_path, output, mask, masks, params)


#: The demo clip's frame rate (a generated folder of frames has none of its own).
DEMO_FPS = 12.0


@click.command(
    cls=GroupedCommand,
    groups=GROUPS,
    short_help="The whole pipeline on a generated clip (no data needed).",
)
@output_option(
    "Output folder (the generated clip goes in OUTDIR/clip).",
    "folder",
    "OUTDIR",
    default=Path("out/demo"),
)
@plugin_options(*RUN_TYPES, defaults=PLUGIN_DEFAULTS)
@run_options
def demo(output: Path, **params: Any) -> None:
    """Run the whole default pipeline on a generated clip (no data, no downloads)."""
    from dmt_core.testing.samples import write_demo_clip

    frames, masks = write_demo_clip(output / "clip")
    params["force"] = True  # the demo's folder is its own: always replaced
    if params.get("fps") is None:
        params["fps"] = DEMO_FPS
    execute(frames, output, None, masks, params)
