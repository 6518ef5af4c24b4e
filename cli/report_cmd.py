"""``dmt report``: a self-contained HTML page about a run (clip, sketch, trajectories, losses,
metrics)."""

from __future__ import annotations

from pathlib import Path

import click

from dmt_cli.progress import RichProgress


@click.command(short_help="One offline HTML page about a run.")
@click.argument("outdir", type=click.Path(file_okay=False, path_type=Path))
@click.option(
    "--video",
    "video_path",
    type=click.Path(path_type=Path),
    help="The clip the run used (default: the source recorded in the animation).",
)
@click.option(
    "--fps", type=click.FloatRange(min=0, min_open=True), help="Frame rate of an image folder."
)
@click.option(
    "--tracks",
    "tracks_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Tracks for the track metrics (default: the run's own OUTDIR/tracks.npz).",
)
@click.option("--no-metrics", is_flag=True, help="Leave the metrics table out (faster).")
@click.option("--force", is_flag=True, help="Overwrite an existing report.html.")
@click.option("-q", "--quiet", is_flag=True, help="No progress display.")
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
    from dmt_core.animation import SketchAnimation
    from dmt_core.atomic import atomic_path, check_writable
    from dmt_core.errors import InputError
    from dmt_core.evaluation import evaluate, placement, read_record
    from dmt_core.evaluation.evaluate import canvas_frames, render_ink
    from dmt_core.evaluation.report import build_page
    from dmt_core.pipeline.names import ANIMATION_NAME, TRACKS_NAME
    from dmt_core.pipeline.plugins import DEFAULT_PLUGINS
    from dmt_core.registry import get_plugin
    from dmt_core.tracks import Tracks
    from dmt_core.video import Video

    animation_path = outdir / ANIMATION_NAME
    if not animation_path.is_file():
        raise InputError(f"{str(outdir)!r} holds no animation.dmt; give the folder `dmt run` wrote")
    target = check_writable(outdir / "report.html", force)
    animation = SketchAnimation.load(animation_path)
    record = read_record(animation_path)
    if video_path is None:
        source = dict(animation.metadata).get("source")
        if not source or not Path(source).exists():
            raise InputError(
                f"the run's source video {source!r} is not there; give it with --video"
            )
        video_path = Path(source)
    if fps is None and record:
        fps = record.get("config", {}).get("fps") or record.get("frames", {}).get("fps")
    video = Video.open(video_path, fps=fps)
    rasterizer = get_plugin("rasterizer", DEFAULT_PLUGINS["rasterizer"])
    masks, masker_name = _saved_masks(outdir)
    with RichProgress(quiet) as progress:
        where = placement(animation, video, record)
        frames, _ = canvas_frames(video, where, None)
        ink = render_ink(animation, animation.frame_times(), rasterizer)
        evaluation = None
        if not no_metrics:
            own = outdir / TRACKS_NAME
            tracks_file = tracks_file or (own if own.is_file() else None)
            tracks = Tracks.load(tracks_file) if tracks_file else None
            encoder = get_plugin("encoder", DEFAULT_PLUGINS["encoder"])
            masker = None if masks is not None else _recorded_masker(record)
            evaluation = evaluate(
                animation, video, rasterizer, encoder, masker, tracks, record, progress,
                canvas_masks=masks,
            )  # fmt: skip
    title = f"dmt report: {outdir.name}"
    page = build_page(animation, frames, ink, record, evaluation, title, masks, masker_name)
    with atomic_path(target, force=force) as temporary:
        temporary.write_text(page, encoding="utf-8")
    click.echo(str(target))


def _saved_masks(outdir: Path):
    """The run's own canvas masks (OUTDIR/masks.npz) and their masker's name; (None, name)
    where the masker was ``none`` (no object: edges everywhere) or the run saved none."""
    from dmt_core.pipeline.names import MASKS_NAME
    from dmt_core.pipeline.saved_masks import load_canvas_masks

    if not (outdir / MASKS_NAME).is_file():
        return None, ""
    masks, masker = load_canvas_masks(outdir / MASKS_NAME)
    return (None if masker == "none" else masks), masker


def _recorded_masker(record):
    """For a run that saved no masks.npz: its masker with its recorded options, when it made
    masks from the user's files
    (``files``, or ``propagate`` from keyframes) and those files are still there."""
    from dmt_core.errors import DmtError
    from dmt_core.registry import get_plugin

    masker = (record or {}).get("plugins", {}).get("masker", {})
    if masker.get("name") not in ("files", "propagate"):
        return None
    options = {k: v for k, v in masker.get("options", {}).items() if v != "none"}
    try:
        plugin = get_plugin("masker", masker["name"], **options)
        plugin.validate()
    except DmtError:
        return None  # the files moved: no masks, edges everywhere
    return plugin
