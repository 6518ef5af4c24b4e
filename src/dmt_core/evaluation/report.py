"""``dmt report``: one self-contained HTML page about a run.

The page shows the input clip and the sketch side by side, playing in sync under one scrubber,
the control-point trajectories of a chosen stroke over the frame (as the paper's teaser), the
loss curves of run.json and the metrics table of ``dmt eval``. Everything is inline (frames as
data URIs, charts as inline SVG, no script or style from elsewhere) and a Content-Security-Policy
forbids the page to load anything else, so it opens offline and from a stranger safely.
"""

from __future__ import annotations

import base64
import html
import io
import json
import string
from typing import Any

import numpy as np

from dmt_core.data.animation import SketchAnimation
from dmt_core.evaluation.evaluate import MEASURES, Evaluation

TERM_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2")
CHART = (520, 200)


def template() -> string.Template:
    """The page (report.html beside this module), with $-placeholders."""
    from importlib.resources import files

    return string.Template(files("dmt_core.evaluation").joinpath("report.html").read_text())


def data_uri(image: np.ndarray, kind: str = "PNG") -> str:
    """An (H, W) or (H, W, 3) uint8 image as a data: URI."""
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format=kind, **({"quality": 85} if kind == "JPEG" else {}))
    mime = "jpeg" if kind == "JPEG" else "png"
    return f"data:image/{mime};base64," + base64.b64encode(buffer.getvalue()).decode()


MASK_PANEL = '<div class="panel"><h3>mask ({masker})</h3><img id="mask" alt="mask"></div>'
MASK_OUTLINE = (230, 25, 75)  # RGB


def shown_mask(frame: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(S, S, 3) uint8: ``frame`` washed out where ``mask`` (S, S) is false, its outline drawn."""
    import cv2

    shown = np.where(mask[..., None], frame, (frame.astype(np.uint16) + 3 * 255) // 4)
    shown = np.ascontiguousarray(shown.astype(np.uint8))
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(shown, contours, -1, MASK_OUTLINE, 1)
    return shown


#: Frames in the report's strip of mask and sketch thumbnails, spread over the clip.
THUMBNAILS = 8
THUMBNAIL_PX = 96


def flagged_frames(record: dict[str, Any] | None, masks: np.ndarray, indices: list[int]) -> set:
    """The canvas frames (indices into ``masks``) the mask checks flag: those the run's own
    checks flagged (run.json ``masks.problems``, video frame numbers, ``indices`` mapping the
    canvas frames to them), else, for runs recorded before it, the checks on ``masks``."""
    recorded = (record or {}).get("masks", {}).get("problems")
    if recorded is None:
        from dmt_core.pipeline.canvas.mask_checks import mask_problems

        return {t for problem in mask_problems(masks) for t in problem.frames}
    video_frames = {f for problem in recorded for f in problem["frames"]}
    return {t for t, frame in enumerate(indices) if frame in video_frames}


def mask_overview(
    video_frames: np.ndarray,
    masks: np.ndarray,
    ink: np.ndarray,
    indices: list[int],
    flagged: set,
) -> str:
    """The masks over the whole clip: their coverage of the canvas per frame (the ``flagged``
    frames, :func:`flagged_frames`, in red), and a strip of mask and sketch thumbnails at
    ``THUMBNAILS`` frames spread over the clip (``indices``: each frame's video frame
    number)."""
    coverage = masks.reshape(len(masks), -1).mean(axis=1)
    width, height = CHART
    top = max(float(coverage.max()), 1e-6)
    x = 40 + (width - 50) * np.arange(len(coverage)) / max(1, len(coverage) - 1)
    y = 10 + (height - 40) * (1 - coverage / top)
    points = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(x, y, strict=True))
    marks = "".join(
        f'<circle class="flagged" cx="{x[t]:.1f}" cy="{y[t]:.1f}" r="3" fill="#d62728"/>'
        for t in sorted(flagged)
    )
    chart = (
        f'<svg id="coverage" width="{width}" height="{height}" viewBox="0 0 {width} {height}">'
        f'<rect x="40" y="10" width="{width - 50}" height="{height - 40}" fill="#fafafa" '
        f'stroke="#ccc"/><polyline fill="none" stroke="#1f77b4" stroke-width="1.5" '
        f'points="{points}"/>{marks}<text x="2" y="16" font-size="10">{top:.0%}</text>'
        f'<text x="2" y="{height - 30}" font-size="10">0%</text></svg>'
    )
    picked = np.unique(np.linspace(0, len(masks) - 1, min(THUMBNAILS, len(masks))).round())
    cells = []
    for t in picked.astype(int):
        shown = shown_mask(video_frames[t], masks[t])
        sketch = (np.clip(ink[t], 0, 1) * 255).astype(np.uint8)  # 1 = paper
        style = f'width="{THUMBNAIL_PX}" height="{THUMBNAIL_PX}"'
        cells.append(
            f'<figure class="thumb{" flagged" if t in flagged else ""}">'
            f'<img {style} alt="mask" src="{data_uri(shown, "JPEG")}">'
            f'<img {style} alt="sketch" src="{data_uri(sketch)}">'
            f"<figcaption>frame {indices[t]}</figcaption></figure>"
        )
    return (
        '<div class="row"><div><h3>mask coverage of the canvas per frame (red: frames the mask '
        f"checks flag)</h3>{chart}</div><div><h3>masks and sketch across the clip</h3>"
        f'<div id="strip" class="row">{"".join(cells)}</div></div></div>'
    )


def loss_chart(losses: list[dict[str, float]], terms: list[str]) -> str:
    """Inline SVG: each term's loss per iteration, log scale."""
    width, height = CHART
    if not losses:
        return "<p>No iterations were run.</p>"
    names = [n for n in ["total", *terms] if all(n in row for row in losses)]
    values = {n: np.array([max(row[n], 1e-12) for row in losses]) for n in names}
    positive = np.concatenate([v[v > 1e-12] for v in values.values()] or [np.ones(1)])
    low, high = np.log10(positive.min()), np.log10(positive.max())
    high = high if high > low else low + 1
    lines, legend = [], []
    for k, name in enumerate(names):
        series = np.log10(values[name])
        x = 40 + (width - 50) * np.arange(len(series)) / max(1, len(series) - 1)
        y = 10 + (height - 40) * (high - np.clip(series, low, high)) / (high - low)
        points = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(x, y, strict=True))
        colour = TERM_COLOURS[k % len(TERM_COLOURS)]
        lines.append(
            f'<polyline class="loss" data-term="{html.escape(name)}" fill="none" '
            f'stroke="{colour}" stroke-width="1.5" points="{points}"/>'
        )
        legend.append(f'<span style="color:{colour}">&#9632; {html.escape(name)}</span>')
    axis = (
        f'<text x="2" y="16" font-size="10">1e{high:.1f}</text>'
        f'<text x="2" y="{height - 30}" font-size="10">1e{low:.1f}</text>'
        f'<text x="{width - 60}" y="{height - 5}" font-size="10">{len(losses)} it.</text>'
    )
    return (
        f'<svg id="losses" width="{width}" height="{height}" viewBox="0 0 {width} {height}">'
        f'<rect x="40" y="10" width="{width - 50}" height="{height - 40}" fill="#fafafa" '
        f'stroke="#ccc"/>{"".join(lines)}{axis}</svg><div>{" ".join(legend)}</div>'
    )


def metrics_table(evaluation: Evaluation | None) -> str:
    if evaluation is None:
        return "<p>Metrics were not computed.</p>"
    values = evaluation.as_dict()
    body = []
    for key, label, unit in MEASURES:
        value = values.get(key)
        shown = "&ndash;" if value is None else f"{value:.4g}"
        body.append(f"<tr><td>{html.escape(label)}</td><td>{shown}</td><td>{unit}</td></tr>")
    for key, value in values.get("cost", {}).items():
        shown = "&ndash;" if value is None else f"{value:.4g}"
        body.append(
            f"<tr><td>{html.escape(key.replace('_', ' '))}</td><td>{shown}</td><td></td></tr>"
        )
    return (
        '<table id="metrics"><tr><th>measure</th><th>value</th><th>unit</th></tr>'
        + "".join(body)
        + "</table>"
    )


def build_page(
    animation: SketchAnimation,
    video_frames: np.ndarray,
    sketch_ink: np.ndarray,
    record: dict[str, Any] | None,
    evaluation: Evaluation | None,
    title: str,
    masks: np.ndarray | None = None,
    masker: str = "",
) -> str:
    """The report page.

    Args:
        animation: the run's animation.
        video_frames: (F, S, S, 3) uint8, the video under the canvas at the source frames.
        sketch_ink: (F, S, S) float ink in [0, 1] of the animation at the same frames.
        record: run.json, for the loss curves, or None.
        evaluation: the metrics, or None.
        title: the page title.
        masks: (F, S, S) bool object masks the run used (shown as their own panel), or None.
        masker: the name of the masker that made them.
    """
    times = animation.frame_times()
    trajectories = animation.control_points(times)  # (F, S, P, 2)
    payload = {
        "fps": animation.fps,
        "size": list(animation.canvas_size),
        "video": [data_uri(f, "JPEG") for f in video_frames],
        "sketch": [data_uri((np.clip(i, 0, 1) * 255).astype(np.uint8)) for i in sketch_ink],
        "trajectories": np.round(trajectories, 2).transpose(1, 2, 0, 3).tolist(),  # (S, P, F, 2)
        "masks": None
        if masks is None
        else [data_uri(shown_mask(f, m), "JPEG") for f, m in zip(video_frames, masks, strict=True)],
    }
    losses = (record or {}).get("losses", [])
    terms = list((record or {}).get("losses_used", []))
    config = (record or {}).get("config", {})
    settings = ", ".join(
        f"{k} {config[k]}"
        for k in ("strokes", "iterations", "basis", "size", "seed")
        if k in config
    )
    return template().substitute(
        title=html.escape(title),
        settings=html.escape(settings),
        strokes=animation.num_strokes,
        options="".join(
            f'<option value="{s}">stroke {s}</option>' for s in range(animation.num_strokes)
        ),
        side=animation.canvas_size[0],
        # Small canvases are shown enlarged (crisp pixels are not the point; the drawing is).
        display=max(256, animation.canvas_size[0]),
        mask_panel="" if masks is None else MASK_PANEL.format(masker=html.escape(masker)),
        mask_overview="" if masks is None else _overview(video_frames, masks, sketch_ink, record),
        losses=loss_chart(losses, terms),
        metrics=metrics_table(evaluation),
        payload=json.dumps(payload, separators=(",", ":")).replace("</", "<\\/"),
    )


def _overview(video_frames, masks, ink, record) -> str:
    indices = _video_indices(record, len(masks))
    return mask_overview(video_frames, masks, ink, indices, flagged_frames(record, masks, indices))


def _video_indices(record: dict[str, Any] | None, count: int) -> list[int]:
    """Each canvas frame's video frame number (run.json's), else 0, 1, ..."""
    indices = (record or {}).get("frames", {}).get("video_indices")
    return list(indices) if indices and len(indices) == count else list(range(count))
