"""A run folder's report: OUTDIR/report.html from its animation, record, masks and clip."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dmt_core.data.animation import SketchAnimation
from dmt_core.data.atomic import atomic_path, check_writable
from dmt_core.data.tracks import Tracks
from dmt_core.data.video import Video
from dmt_core.errors import DmtError, InputError
from dmt_core.evaluation.evaluate import canvas_frames, evaluate, placement, read_record, render_ink
from dmt_core.evaluation.report import build_page
from dmt_core.pipeline.output.run_folder import (
    ANIMATION_NAME,
    MASKS_NAME,
    TRACKS_NAME,
    load_canvas_masks,
)
from dmt_core.pipeline.settings.run_plugins import DEFAULT_PLUGINS
from dmt_core.plugin.interfaces import Masker
from dmt_core.plugin.registry import get_plugin
from dmt_core.progress import ProgressCallback

#: The report's file name in the run's folder.
REPORT_NAME = "report.html"


def write_report(
    outdir: Path,
    video_path: Path | None = None,
    fps: float | None = None,
    tracks_file: Path | None = None,
    metrics: bool = True,
    force: bool = False,
    progress: ProgressCallback | None = None,
) -> Path:
    """Write ``outdir/report.html`` for the run in ``outdir`` (what ``dmt report`` does).

    Args:
        video_path: the clip the run used (default: the source recorded in the animation).
        fps: the frame rate of an image folder (default: the run's).
        tracks_file: tracks for the track metrics (default: the run's own tracks.npz).
        metrics: include the metrics table (slower).
        force: replace an existing report.

    Returns:
        The report's path.

    Raises:
        InputError: ``outdir`` holds no run, or its clip is not where it was.
        OutputExistsError: a report is there and ``force`` is not given.
    """
    animation_path = outdir / ANIMATION_NAME
    if not animation_path.is_file():
        raise InputError(f"{str(outdir)!r} holds no animation.dmt; give the folder `dmt run` wrote")
    target = check_writable(outdir / REPORT_NAME, force)
    animation = SketchAnimation.load(animation_path)
    record = read_record(animation_path)
    video = Video.open(video_path or _source(animation), fps=fps or _recorded_fps(record))
    rasterizer = get_plugin("rasterizer", DEFAULT_PLUGINS["rasterizer"])
    masks, masker_name = _saved_masks(outdir)
    frames, _ = canvas_frames(video, placement(animation, video, record), None)
    ink = render_ink(animation, animation.frame_times(), rasterizer)
    evaluation = None
    if metrics:
        own = outdir / TRACKS_NAME
        tracks_file = tracks_file or (own if own.is_file() else None)
        tracks = Tracks.load(tracks_file) if tracks_file else None
        encoder = get_plugin("encoder", DEFAULT_PLUGINS["encoder"])
        masker = None if masks is not None else _recorded_masker(record)
        evaluation = evaluate(
            animation,
            video,
            rasterizer,
            encoder,
            masker,
            tracks,
            record,
            progress,
            canvas_masks=masks,
        )
    title = f"dmt report: {outdir.name}"
    page = build_page(animation, frames, ink, record, evaluation, title, masks, masker_name)
    with atomic_path(target, force=force) as temporary:
        temporary.write_text(page, encoding="utf-8")
    return target


def _source(animation: SketchAnimation) -> Path:
    source = dict(animation.metadata).get("source")
    if not source or not Path(source).exists():
        raise InputError(f"the run's source video {source!r} is not there; give it with --video")
    return Path(source)


def _recorded_fps(record: dict[str, Any] | None) -> float | None:
    if not record:
        return None
    return record.get("config", {}).get("fps") or record.get("frames", {}).get("fps")


def _saved_masks(outdir: Path) -> tuple[np.ndarray | None, str]:
    """The run's own canvas masks (OUTDIR/masks.npz) and their masker's name; (None, name)
    where the masker was ``none`` (no object: edges everywhere) or the run saved none."""
    if not (outdir / MASKS_NAME).is_file():
        return None, ""
    masks, masker = load_canvas_masks(outdir / MASKS_NAME)
    return (None if masker == "none" else masks), masker


def _recorded_masker(record: dict[str, Any] | None) -> Masker | None:
    """For a run that saved no masks.npz: its masker with its recorded options, when it made
    masks from the user's files (``files``, or ``propagate`` from keyframes) and those files
    are still there."""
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
