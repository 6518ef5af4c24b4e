"""``dmt report``: a self-contained HTML page about a run (clip, sketch, trajectories, losses,
metrics)."""

from __future__ import annotations

from pathlib import Path

import click

from dmt_cli.config_options import fps_option
from dmt_cli.file_options import force_option
from dmt_cli.progress import RichProgress, quiet_option


@click.command(short_help="One offline HTML page about a run.")
@click.argument("outdir", type=click.Path(file_okay=False, path_type=Path))
@click.option(
    "--video",
    "video_path",
    type=click.Path(path_type=Path),
    help="The clip the run used (default: the source recorded in the animation).",
)
@fps_option()
@click.option(
    "--tracks",
    "tracks_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Tracks for the track metrics (default: the run's own OUTDIR/tracks.npz).",
)
@click.option("--no-metrics", is_flag=True, help="Leave the metrics table out (faster).")
@force_option("Overwrite an existing report.html.")
@quiet_option()
def report(
    outdir: Path,
    video_path: Path | None,
    fps: float | None,
    tracks_file: Path | None,
    no_metrics: bool,
    force: bool,
    quiet: bool,
) -> None:
    """Write OUTDIR/report.html for the run in OUTDIR (animation.dmt, run.json)."""
    from dmt_core.evaluation.run_report import write_report

    with RichProgress(quiet) as progress:
        target = write_report(
            outdir,
            video_path,
            fps,
            tracks_file,
            metrics=not no_metrics,
            force=force,
            progress=progress,
        )
    click.echo(str(target))
