"""OUTROOT/index.html: every clip of a batch at a glance, one self-contained offline page (as
the report: images inline, a Content-Security-Policy that loads nothing)."""

from __future__ import annotations

import base64
import html
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from dmt_core.data.atomic import atomic_path
from dmt_core.pipeline.output.run_folder import ANIMATION_NAME
from dmt_plugins.commands.batch.driver import ClipRecord
from dmt_plugins.commands.batch.manifest import ClipJob

if TYPE_CHECKING:
    from dmt_core.data.animation import SketchAnimation

GALLERY_NAME = "index.html"
THUMBNAIL = 224  # px, the longer side of a first frame
PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy"
 content="default-src 'none'; img-src data:; style-src 'unsafe-inline'">
<title>dmt batch: {title}</title>
<style>
body {{ font-family: sans-serif; margin: 16px; color: #222; }}
.clips {{ display: flex; flex-wrap: wrap; gap: 16px; }}
.clip {{ border: 1px solid #ccc; padding: 8px; width: 470px; }}
.clip img {{ width: 224px; height: 224px; object-fit: contain; background: #fff;
  border: 1px solid #eee; }}
.failed {{ border-color: #d62728; }} .error {{ color: #d62728; font-size: 13px; }}
td {{ padding: 0 8px 0 0; font-size: 13px; }}
</style></head><body>
<h2>dmt batch: {title}</h2><p>{summary}</p>
<div class="clips">
{cards}
</div></body></html>
"""


def write_gallery(outroot: Path, jobs: Sequence[ClipJob], records: Sequence[ClipRecord]) -> Path:
    """Write OUTROOT/index.html for ``records`` (one per job, in order)."""
    cards = [_card(outroot, job, record) for job, record in zip(jobs, records, strict=True)]
    failed = sum(r.status == "failed" for r in records)
    page = PAGE.format(
        title=html.escape(outroot.name),
        summary=f"{len(records)} clips, {failed} failed",
        cards="\n".join(cards),
    )
    target = outroot / GALLERY_NAME
    with atomic_path(target, force=True) as temp:
        Path(temp).write_text(page, encoding="utf-8")
    return target


def _card(outroot: Path, job: ClipJob, record: ClipRecord) -> str:
    from dmt_core.data.animation import SketchAnimation

    name = html.escape(job.name)
    if record.status == "failed":
        return (
            f'<div class="clip failed" data-clip="{name}"><h3>{name}</h3>'
            f'<p class="error">failed: {html.escape(record.error)}</p></div>'
        )
    folder = outroot / job.name
    animation = SketchAnimation.load(folder / ANIMATION_NAME)
    images = [
        f'<img alt="first frame" src="{_first_frame(job)}">',
        f'<img alt="sketch" class="sketch" src="{_sketch(animation)}">',
    ]
    shape = f"{animation.num_frames_at(animation.fps)} x {animation.num_strokes}"
    rows = {
        "frames and strokes": shape,
        "final loss": record.final_loss,
        "wall time": None if record.wall_s is None else f"{record.wall_s:.1f} s",
    }
    table = "".join(
        f"<tr><td>{k}</td><td>{html.escape(str(v))}</td></tr>" for k, v in rows.items() if v
    )
    link = (
        f'<p><a href="{name}/report.html">report</a></p>'
        if (folder / "report.html").is_file()
        else ""
    )
    return (
        f'<div class="clip" data-clip="{name}"><h3>{name}</h3>{"".join(images)}'
        f"<table>{table}</table>{link}</div>"
    )


def _first_frame(job: ClipJob) -> str:
    import cv2

    from dmt_core.data.video import Video
    from dmt_core.evaluation.report import data_uri

    frame = Video.open(job.inputs["video"]).frame(0)
    scale = THUMBNAIL / max(frame.shape[:2])
    return data_uri(
        cv2.resize(frame, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA), "JPEG"
    )


def _sketch(animation: SketchAnimation) -> str:
    """The animation as an animated SVG (the svg exporter's), as a data: URI."""
    from dmt_plugins.exporters.svg import AnimatedSvgExporter

    with tempfile.TemporaryDirectory() as scratch:
        path = Path(scratch) / "sketch.svg"
        AnimatedSvgExporter().export(animation, path, animation.fps)
        data = path.read_bytes()
    return "data:image/svg+xml;base64," + base64.b64encode(data).decode()
