"""``dmt export``: re-export a saved animation at any frame rate, without optimising again."""

from __future__ import annotations

from pathlib import Path

import click

from dmt_cli.output_options import output_options
from dmt_cli.progress import RichProgress
from dmt_cli.selection import PluginSelection, plugin_options


@click.command(short_help="Re-export a .dmt animation to other formats and frame rates.")
@click.argument("animation", type=click.Path(dir_okay=False, path_type=Path))
@plugin_options("exporter")
@output_options
@click.option(
    "-o",
    "--output",
    type=click.Path(path_type=Path),
    required=True,
    metavar="PATH",
    help="Output file (one exporter) or folder (several: sketch.<suffix> inside it).",
)
@click.option("--force", is_flag=True, help="Overwrite existing outputs.")
@click.option("-q", "--quiet", is_flag=True, help="No progress display.")
@click.pass_context
def export(
    ctx: click.Context,
    animation: Path,
    fps_out: float | None,
    placement: str,
    output: Path,
    force: bool,
    quiet: bool,
    **plugin_params: object,
) -> None:
    """Export ANIMATION (a native .dmt file) with one or more --exporter plugins."""
    from dmt_core.animation import SketchAnimation
    from dmt_core.export import export_animation, output_paths

    selection = PluginSelection.from_params(plugin_params, types=("exporter",))
    if not selection.chosen("exporter", None):
        raise click.UsageError("choose at least one --exporter (see `dmt plugins --type exporter`)")
    exporters = selection.create("exporter")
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
            fps=fps_out,
            force=force,
            progress=progress,
            placement=placement,
        )
    for path in written:
        click.echo(str(path))
