"""``dmt run`` (a clip to a sketch animation) and ``dmt demo`` (the same on a generated clip).

Their settings are :class:`dmt_core.pipeline.RunConfig`'s fields, one option each (derived in
:mod:`dmt_cli.config_options`), and the ``[run]`` table of ``--config``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from dmt_cli.config_options import dataclass_options, flag_error, given_values
from dmt_cli.file_options import output_option
from dmt_cli.help import GroupedCommand
from dmt_cli.plugin_options import choices_from_params, mask_options, plugin_options
from dmt_cli.progress import RichProgress, quiet_option
from dmt_core.errors import ConfigTableError, OptionError
from dmt_core.pipeline.run_plugins import DEFAULT_EXPORTERS, DEFAULT_PLUGINS
from dmt_core.pipeline.selection import Choices
from dmt_core.pipeline.settings import (
    OUTPUT_OWNER,
    OWNER,
    RUN_TYPES,
    SHORTHANDS,
    OutputSettings,
    RunConfig,
    put_shorthand,
)

PLUGIN_DEFAULTS = {**DEFAULT_PLUGINS, "exporter": ", ".join(DEFAULT_EXPORTERS)}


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


def selected(params: dict[str, Any]) -> Choices:
    """The command line as the core's choices: plugins, ``[run]`` and ``[output]`` values."""
    flags = [s.flag for s in SHORTHANDS if params.pop(s.flag.replace("-", "_"), False)]
    given = given_values(RunConfig, params)
    tables = {"run": given, "output": given_values(OutputSettings, params)}
    for flag in flags:
        put_shorthand(tables, flag)
    return choices_from_params(params, types=RUN_TYPES, settings=tables)


def settings(choices: Choices) -> tuple[RunConfig, OutputSettings]:
    """The run's settings, an error naming the flag the user typed (or the config table)."""
    try:
        return choices.run_config(), choices.output_settings()
    except OptionError as error:
        for table, settings_cls in (("run", RunConfig), ("output", OutputSettings)):
            if error.key in choices.given_settings.get(table, {}):
                owner = OWNER if table == "run" else OUTPUT_OWNER
                raise flag_error(error, settings_cls, owner) from None
        if isinstance(error, ConfigTableError):  # "--config [run]: ..."
            raise click.UsageError(f"--{error}") from None
        raise click.UsageError(str(error)) from None  # settings that do not go together


def execute(
    video_path: Path,
    output: Path,
    mask: Path | None,
    masks: Path | None,
    tracks_file: Path | None,
    params: dict[str, Any],
) -> None:
    choices = selected(params)
    config, _ = settings(choices)  # errors name the flag the user typed
    given = mask is not None or masks is not None
    choices.check(masks_given=given)  # names and option keys before the progress display
    from dmt_core.pipeline.runner import run_selected  # imports torch: only when running

    with RichProgress(params["quiet"]) as progress:
        result = run_selected(
            video_path,
            output,
            choices,
            mask=mask,
            masks=masks,
            tracks=tracks_file,
            progress=progress,
        )
    losses = result.record["losses"]
    last = f"final loss {losses[-1]['total']:.4f}" if losses else "not optimised (0 iterations)"
    frames_used = len(result.record["frames"]["video_indices"])
    click.echo(f"{output}: {config.strokes} strokes x {frames_used} frames, {last}")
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
    tracks_file: Path | None,
    **params: Any,
) -> None:
    """Turn VIDEO (a file or a folder of frames) into a vector sketch animation in OUTDIR.

    The sketch is drawn on a square crop around the object (--size px); --placement video puts
    it in the video's own frame, --exporter overlay draws it over the video. Without --mask or
    --masks the default masker chooses a mask itself and says which."""
    execute(video_path, output, mask, masks, tracks_file, params)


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
    from dmt_core.data.samples import write_demo_clip

    frames, masks = write_demo_clip(output / "clip")
    params["force"] = True  # the demo's folder is its own: always replaced
    if params.get("fps") is None:
        params["fps"] = DEMO_FPS
    execute(frames, output, None, masks, None, params)
