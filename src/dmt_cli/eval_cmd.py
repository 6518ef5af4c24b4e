"""``dmt eval``: how good is a sketch animation? The measures of docs/metrics.md."""

from __future__ import annotations

import json
from pathlib import Path

import click

from dmt_cli.config_options import fps_option
from dmt_cli.plugin_options import mask_input, mask_options, plugin_options, plugin_selection
from dmt_cli.progress import RichProgress, quiet_option


@click.command(name="eval", short_help="Score an animation against its clip (docs/metrics.md).")
@click.argument("animation", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--video",
    "video_path",
    type=click.Path(path_type=Path),
    required=True,
    help="The clip the animation was made from (file or image folder).",
)
@click.option(
    "--tracks",
    "tracks_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Tracks covering the animation's frames (held-out ones, or the run's own "
    "tracks.npz): track error, compensated flicker.",
)
@mask_options
@fps_option()
@click.option("--no-encoder", is_flag=True, help="Skip encoder_similarity.")
@click.option(
    "--device",
    default="auto",
    show_default=True,
    help="torch device: auto (cuda when torch sees one), cpu, cuda:N.",
)
@plugin_options("encoder", "rasterizer", "masker")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@quiet_option()
def eval_command(
    animation: Path,
    video_path: Path,
    tracks_file: Path | None,
    mask: Path | None,
    masks: Path | None,
    fps: float | None,
    no_encoder: bool,
    device: str,
    as_json: bool,
    quiet: bool,
    **plugin_params: object,
) -> None:
    """Score ANIMATION (a .dmt file) against VIDEO: jitter, popping, flicker, track adherence,
    edge fidelity, encoder similarity (definitions: docs/metrics.md)."""
    from dmt_core.data.animation import SketchAnimation
    from dmt_core.data.tracks import Tracks
    from dmt_core.data.video import Video
    from dmt_core.evaluation import evaluate, read_record
    from dmt_core.evaluation.evaluate import MEASURES
    from dmt_core.pipeline.settings.run_config import resolve_device

    types = ("encoder", "rasterizer", "masker")
    chosen = plugin_selection(plugin_params, types, mask_input(mask, masks))
    video = Video.open(video_path, fps=fps)
    selection = chosen.with_frame_count(len(video))
    rasterizer = selection.create_one("rasterizer")
    encoder = None if no_encoder else selection.create_one("encoder")
    masker = selection.create_if_chosen("masker")
    loaded = SketchAnimation.load(animation)
    tracks = Tracks.load(tracks_file) if tracks_file is not None else None
    with RichProgress(quiet or as_json) as progress:
        result = evaluate(
            loaded,
            video,
            rasterizer,
            encoder,
            masker,
            tracks,
            read_record(animation),
            progress,
            resolve_device(device),
        )
    values = result.as_dict()
    if as_json:
        click.echo(json.dumps(values, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{animation} ({result.frames} frames)")
    for column in ("measure", "value", "unit"):
        table.add_column(column)
    for key, label, unit in MEASURES:
        value = values[key]
        table.add_row(label, "-" if value is None else f"{value:.4g}", unit)
    for key, value in values["cost"].items():
        table.add_row(key.replace("_", " "), "-" if value is None else f"{value:.4g}", "")
    Console().print(table)
