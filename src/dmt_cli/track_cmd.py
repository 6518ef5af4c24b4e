"""``dmt track``: point tracks for a clip, from any tracker plugin."""

from __future__ import annotations

from pathlib import Path

import click

from dmt_cli.config_options import fps_option, frames_option
from dmt_cli.file_options import force_option, output_option, preview_option
from dmt_cli.plugin_options import mask_input, mask_options, plugin_options, plugin_selection
from dmt_cli.progress import RichProgress, quiet_option
from dmt_core.data.frames import FrameRange


def read_queries(path: Path):
    """(N, 3) float32 queries (t, x, y) from an npz (key ``queries``) or a CSV ``t,x,y``."""
    import numpy as np

    from dmt_core.data.archive import read_arrays
    from dmt_core.errors import DmtError, FormatError, InputError

    if not path.is_file():
        raise InputError(f"queries file {str(path)!r} does not exist")
    try:
        if path.suffix.lower() == ".npz":
            arrays = read_arrays(path, f"queries file {str(path)!r}")
            if "queries" not in arrays:
                raise FormatError(f"queries file {str(path)!r} has no 'queries' array")
            queries = np.asarray(arrays["queries"], np.float64)
        else:
            text = [line for line in path.read_text().splitlines() if line.strip()]
            if text and not text[0].split(",")[0].strip().lstrip("-").replace(".", "").isdigit():
                text = text[1:]  # a header row
            queries = np.array([[float(v) for v in line.split(",")] for line in text])
    except DmtError:
        raise  # the archive's own checks name the file
    except ValueError as error:
        raise FormatError(f"queries file {str(path)!r}: {error}") from None
    if queries.ndim != 2 or queries.shape[1] != 3 or len(queries) == 0:
        raise FormatError(
            f"queries file {str(path)!r} must hold rows t,x,y; got shape {queries.shape}"
        )
    if not np.isfinite(queries).all():
        raise FormatError(f"queries file {str(path)!r} holds NaN or infinite values")
    if np.abs(queries).max() > 1e7:
        raise FormatError(
            f"queries file {str(path)!r} holds values beyond 1e7; rows are frame, x, y in pixels"
        )
    return queries.astype(np.float32)


@click.command(short_help="Track points through a clip into a tracks file.")
@click.argument("video_path", metavar="VIDEO", type=click.Path(path_type=Path))
@plugin_options("tracker", "masker")
@mask_options
@frames_option("Track only these frames (END exclusive); the tracks file records where they start.")
@click.option(
    "--queries",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Track exactly these points: npz 'queries' (N, 3) or CSV t,x,y.",
)
@fps_option()
@output_option("Tracks file to write (.npz).", "file", "TRACKS.npz")
@preview_option("the tracks")
@force_option()
@quiet_option()
def track(
    video_path: Path,
    mask: Path | None,
    masks: Path | None,
    span: FrameRange,
    queries: Path | None,
    fps: float | None,
    output: Path,
    preview: Path | None,
    force: bool,
    quiet: bool,
    **plugin_params: object,
) -> None:
    """Track points through VIDEO (a video file or a folder of frames) and write TRACKS.npz."""
    from dmt_cli.preview import write_track_preview
    from dmt_core.data.atomic import check_writable
    from dmt_core.data.video import Video
    from dmt_core.pipeline.canvas.prepare import object_masks

    chosen = plugin_selection(plugin_params, ("tracker", "masker"), mask_input(mask, masks))
    video = Video.open(video_path, fps=fps)
    selection = chosen.with_frame_count(len(video))
    tracker = selection.create_one("tracker")
    masker = selection.create_if_chosen("masker")
    for plugin in (tracker, masker):
        if plugin is not None:
            plugin.validate()
    for path in (output, preview):
        if path is not None:
            check_writable(path, force)
    query_rows = read_queries(queries) if queries is not None else None
    with RichProgress(quiet) as progress:
        found = None if masker is None else object_masks(masker, video, span, progress)
        tracks = tracker.track(video, span, queries=query_rows, masks=found, progress=progress)
        tracks.save(output, force=force)
        if preview is not None:
            write_track_preview(video, tracks, preview, force=force, progress=progress)
    shown = 100 * float(tracks.visible.mean()) if tracks.visible.size else 0.0
    click.echo(
        f"{output}: {tracks.num_points} points x {tracks.num_frames} frames, {shown:.1f}% visible"
    )
