"""``dmt export``: re-export a saved animation at any frame rate, without optimising again."""

from __future__ import annotations

from pathlib import Path

import click

from dmt_cli.file_options import output_option
from dmt_cli.output_options import output_options, output_settings
from dmt_cli.plugin_options import plugin_options, plugin_selection
from dmt_cli.progress import RichProgress, quiet_option


@click.command(short_help="Re-export a .dmt animation to other formats and frame rates.")
@click.argument("animation", type=click.Path(dir_okay=False, path_type=Path))
@plugin_options("exporter")
@output_options
@output_option(
    "Output file (one exporter) or folder (several: each one's <stem><suffix> inside it).",
    "either",
    "PATH",
)
@quiet_option()
@click.pass_context
def export(
    ctx: click.Context,
    animation: Path,
    output: Path,
    quiet: bool,
    **params: object,
) -> None:
    """Export ANIMATION (a native .dmt file) with one or more --exporter plugins."""
    from dmt_core.data.animation import SketchAnimation
    from dmt_core.pipeline.output.export import export_animation, output_paths

    settings = output_settings(params)
    choices = plugin_selection(params, ("exporter",))
    if not choices.named("exporter"):
        raise click.UsageError("choose at least one --exporter (see `dmt plugins --type exporter`)")
    exporters = choices.create("exporter")
    for exporter in exporters:
        exporter.validate()
    loaded = SketchAnimation.load(animation)
    if len(exporters) == 1:
        paths = [output]
    else:
        output.mkdir(parents=True, exist_ok=True)
        paths = output_paths(exporters, output)
    with RichProgress(quiet) as progress:
        written = export_animation(
            loaded,
            exporters,
            paths,
            fps=settings.fps_out,
            force=settings.force,
            progress=progress,
            placement=settings.placement,
        )
    for path in written:
        click.echo(str(path))
