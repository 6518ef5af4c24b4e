"""Scoring one sketch animation against its video: placement, rendering and the metrics."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dmt_core.data.animation import SketchAnimation
from dmt_core.data.text_files import read_json
from dmt_core.data.tracks import Tracks
from dmt_core.data.video import Video
from dmt_core.errors import InputError
from dmt_core.evaluation import metrics
from dmt_core.evaluation.shape import ShapeScores, shape_scores
from dmt_core.motion.bezier import stroke_samples
from dmt_core.motion.canvas_box import CanvasBox
from dmt_core.pipeline.output.run_folder import RECORD_NAME
from dmt_core.progress import ProgressCallback, ProgressStage

if TYPE_CHECKING:
    from dmt_core.plugin.interfaces import Encoder, Masker, Rasterizer

#: Frames scored by the per-frame measures (edges, encoder, track error) at most.
SCORED_FRAMES = 24
RENDER_CHUNK = 8
#: Points per cubic the shape measures sample (fine enough that a stroke's share outside the
#: object is measured to a few per cent).
SHAPE_SAMPLES = 32

#: The measures as tables show them: (key, label, unit). "px" are canvas pixels; "video px"
#: the video's, the same for a fixed and a following canvas (docs/metrics.md).
MEASURES = (
    ("jitter", "temporal jitter (mean)", "px/frame^2"),
    ("jitter_p95", "temporal jitter (95th percentile)", "px/frame^2"),
    ("jitter_video", "temporal jitter in the video (mean)", "video px/frame^2"),
    ("popping", "popping (largest jump)", "px"),
    ("seam_jump", "seam: last frame to first", "px"),
    ("seam_ratio", "seam against the median frame step", "x"),
    ("popping_compensated", "popping beyond the tracks' motion", "px"),
    ("flicker", "flicker", "mean |dI|"),
    ("flicker_compensated", "flicker, motion-compensated", "mean |dI|"),
    ("track_error", "track adherence error", "px"),
    ("track_error_video", "track adherence error in the video", "video px"),
    ("edge_chamfer", "edge chamfer distance", "px"),
    ("edge_chamfer_video", "edge chamfer distance in the video", "video px"),
    ("edge_precision", "ink within 3 px of an edge", "share"),
    ("encoder_similarity", "encoder cosine similarity", ""),
    ("spread", "shape: ink spread over the object", "x"),
    ("outline_coverage", "shape: outline drawn", "share"),
    ("ink_outside", "shape: ink outside the object", "share"),
    ("knot", "shape: ink in the densest tenth", "share"),
    ("crossings", "shape: crossings per stroke", ""),
    ("reaching", "shape: strokes reaching out", "share"),
    ("dots", "shape: strokes that are dots", "strokes"),
)


@dataclass(frozen=True)
class Placement:
    """Where the animation's canvas lies in the video.

    Attributes:
        video_indices: (F,) the video frame under each source frame of the animation.
        boxes: (F, 3) the square (x0, y0, side) of the video the canvas shows at each of those
            frames, video pixels.
        size: the canvas side in pixels.
    """

    video_indices: np.ndarray
    boxes: np.ndarray
    size: int


@dataclass(frozen=True)
class Evaluation:
    """The measures of docs/metrics.md; None where an input they need was not given (the
    shape measures need masks: :class:`dmt_core.evaluation.shape.ShapeScores`)."""

    jitter: float
    jitter_p95: float
    popping: float
    popping_compensated: float | None
    flicker: float
    flicker_compensated: float | None
    track_error: float | None
    edge_chamfer: float
    edge_precision: float
    encoder_similarity: float | None
    frames: int
    jitter_video: float
    edge_chamfer_video: float
    track_error_video: float | None
    seam_jump: float
    seam_ratio: float
    spread: float | None = None
    outline_coverage: float | None = None
    ink_outside: float | None = None
    knot: float | None = None
    crossings: float | None = None
    reaching: float | None = None
    dots: int | None = None
    cost: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {k: _plain(v) for k, v in asdict(self).items()}


def _plain(value: Any) -> Any:
    if isinstance(value, float):
        return None if not np.isfinite(value) else round(value, 6)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def read_record(animation_path: Path) -> dict[str, Any] | None:
    """The run.json written beside an animation by ``dmt run``, if there is one."""
    path = Path(animation_path).with_name(RECORD_NAME)
    if not path.is_file():
        return None
    return read_json(path, f"run record {str(path)!r}")


def placement(
    animation: SketchAnimation, video: Video, record: dict[str, Any] | None = None
) -> Placement:
    """From the animation's metadata or its run record; without either, the animation is taken
    to cover the video's first frames, letterboxed (as ``--crop none``)."""
    from dmt_core.data.placement import canvas_path_of
    from dmt_core.motion.canvas_path import CanvasPath
    from dmt_core.pipeline.canvas.prepare import square_box

    count = animation.num_frames_at(animation.fps)
    size = int(animation.canvas_size[0])
    canvas = dict(animation.metadata).get("canvas") or (record or {}).get("frames")
    if canvas and canvas.get("placement") == "video":
        raise InputError(
            "the animation was exported in the video's frame (--placement video); evaluate the "
            "run's own animation.dmt"
        )
    if canvas and "video_indices" in canvas:
        indices = np.asarray(canvas["video_indices"], int)
        path = canvas_path_of(canvas)
    else:
        indices = np.arange(count)
        path = CanvasPath.fixed(square_box(np.zeros((1, 1, 1), bool), video.size, "none"))
    if len(indices) != count:
        raise InputError(
            f"the animation has {count} source frames but its record places {len(indices)}"
        )
    if indices.max() >= len(video):
        raise InputError(
            f"the animation needs video frame {indices.max()} but {str(video.path)!r} has "
            f"{len(video)} frames; give the video the animation was made from"
        )
    return Placement(indices, path.frame_boxes(len(indices)), size)


def render_ink(
    animation: SketchAnimation, times: np.ndarray, rasterizer: Rasterizer, device: str = "cpu"
) -> np.ndarray:
    """(T, H, W) float ink in [0, 1] (1 = paper) of the animation at ``times``."""
    import torch

    size = (int(animation.canvas_size[1]), int(animation.canvas_size[0]))
    frames = []
    for first in range(0, len(times), RENDER_CHUNK):
        chunk = times[first : first + RENDER_CHUNK]
        points = torch.from_numpy(animation.control_points(chunk)).float().to(device)
        widths = torch.from_numpy(animation.widths_at(chunk)).float().to(device)
        with torch.no_grad():
            image = rasterizer.render(points, widths, size)
        frames.append(image.mean(1).cpu().numpy())
    return np.concatenate(frames)


def canvas_frames(
    video: Video, where: Placement, masks: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray | None]:
    """The video under the canvas: (F, S, S, 3) uint8 frames and (F, S, S) masks or None.

    Args:
        masks: (F, H, W) bool masks of the video frames ``where.video_indices``, or None.
    """
    from dmt_core.pipeline.canvas.prepare import warp

    frames = np.stack(
        [
            warp(video.frame(int(i)), tuple(box), where.size)
            for i, box in zip(where.video_indices, where.boxes, strict=True)
        ]
    )
    if masks is None:
        return frames, None
    expected = (len(where.video_indices), video.size[1], video.size[0])
    if masks.shape != expected:
        raise InputError(
            f"masks are {masks.shape[0]} x {masks.shape[2]} x {masks.shape[1]} (frames x width x "
            f"height) but the animation's {expected[0]} frames of the video are "
            f"{video.size[0]} x {video.size[1]}"
        )
    placed = np.stack(
        [
            warp(mask.astype(np.uint8), tuple(box), where.size, nearest=True) > 0
            for mask, box in zip(masks, where.boxes, strict=True)
        ]
    )
    return frames, placed


def checked_canvas_masks(masks: np.ndarray, expected: tuple[int, ...]) -> np.ndarray:
    """``masks`` if they are (F, S, S) for the animation's F frames on its S x S canvas."""
    if masks.shape != tuple(expected):
        raise InputError(
            f"the saved masks are {' x '.join(map(str, masks.shape))} but the animation's "
            f"frames on its canvas are {' x '.join(map(str, expected))}"
        )
    return masks


def masks_under(masker: Masker, video: Video, where: Placement) -> np.ndarray:
    """The masker's (F, H, W) masks of the video frames under the animation (only the range
    they span is masked)."""
    from dmt_core.data.frames import FrameRange
    from dmt_core.pipeline.canvas.prepare import object_masks

    first, last = int(where.video_indices.min()), int(where.video_indices.max())
    masks = object_masks(masker, video, FrameRange(first, last + 1), None)
    return masks[where.video_indices - first]


def canvas_tracks(tracks: Tracks, video: Video, where: Placement) -> tuple[np.ndarray, np.ndarray]:
    """Tracks (any pixel frame and range dmt writes, covering the animation's frames) ->
    canvas positions (F, N, 2) and visibility."""
    from dmt_core.pipeline.canvas.prepare import tracks_on_canvas

    positions, visible = tracks_on_canvas(
        tracks, where.video_indices, where.boxes, where.size, video.size
    )
    return np.nan_to_num(positions), visible


def cost_of(record: dict[str, Any] | None) -> dict[str, Any]:
    if not record:
        return {}
    timings = record.get("timings", {})
    return {
        "iterations": len(record.get("losses", [])),
        "wall_s": timings.get("total_s"),
        "optimise_s": timings.get("optimise_s"),
        "peak_rss_mib": record.get("peak_rss_mib"),
    }


def evaluate(
    animation: SketchAnimation,
    video: Video,
    rasterizer: Rasterizer,
    encoder: Encoder | None = None,
    masker: Masker | None = None,
    tracks: Tracks | None = None,
    record: dict[str, Any] | None = None,
    progress: ProgressCallback | None = None,
    device: str = "cpu",
    canvas_masks: np.ndarray | None = None,
) -> Evaluation:
    """Every measure of docs/metrics.md at the animation's source frame rate.

    Args:
        animation: the sketch animation (canvas pixels).
        video: the clip it was made from.
        rasterizer: renders the strokes (the optimisation's, normally ``soft``).
        encoder: for ``encoder_similarity``; None skips it.
        masker: gives the object masks (edges inside the object only), or None (edges
            everywhere).
        tracks: tracks covering the animation's frames (held-out ones, or a run's own
            ``tracks.npz``; any pixel frame dmt writes), for ``track_error`` and
            ``flicker_compensated``, or None.
        record: the run's run.json (placement and cost), or None.
        canvas_masks: (F, S, S) bool masks already on the canvas (a run's ``masks.npz``), used
            instead of ``masker``.
    """
    where = placement(animation, video, record)
    times = animation.frame_times()
    with ProgressStage(progress, "evaluating", total=4) as stage:
        control_points = animation.control_points(times)
        points = stroke_samples(control_points)
        in_video = CanvasBox(where.boxes[:, None, None, :], where.size).to_video(points)
        ink = render_ink(animation, times, rasterizer, device)
        stage.advance()
        masks = None if masker is None else masks_under(masker, video, where)
        frames, placed_masks = canvas_frames(video, where, masks)
        if canvas_masks is not None:
            placed_masks = checked_canvas_masks(canvas_masks, frames.shape[:3])
        scored = scored_frames(len(times))
        tracked = _track_measures(tracks, video, where, ink, (points, in_video), scored)
        stage.advance()
        edge_masks = [None] * len(frames) if placed_masks is None else placed_masks
        fidelity = [
            metrics.edge_fidelity(ink[i] < 0.5, metrics.frame_edges(frames[i], edge_masks[i]))
            for i in scored
        ]
        stage.advance()
        widths = animation.widths_at(times)[scored]
        shape = _shape(control_points[scored], widths, masks, placed_masks, where, scored)
        similarity = None
        if encoder is not None:
            similarity = encoder_similarity(
                encoder, ink[scored], frames[scored], placed_masks, scored, device
            )
        stage.advance()
    return Evaluation(
        **_motion_measures(control_points, points, in_video, ink),
        **tracked,
        **_edge_means(fidelity, where.boxes[scored, 2] / where.size),
        encoder_similarity=similarity,
        frames=len(times),
        **(shape.as_dict() if shape is not None else {}),
        cost=cost_of(record),
    )


def scored_frames(frame_count: int) -> np.ndarray:
    """The frames the per-frame measures score: at most :data:`SCORED_FRAMES`, spread evenly."""
    chosen = np.linspace(0, frame_count - 1, min(SCORED_FRAMES, frame_count)).round()
    return np.unique(chosen).astype(int)


def _motion_measures(
    control_points: np.ndarray, points: np.ndarray, in_video: np.ndarray, ink: np.ndarray
) -> dict[str, Any]:
    """The measures of the strokes' motion alone: jitter (canvas and video pixels), popping,
    flicker and the loop's seam; ``points``: stroke samples on the canvas and ``in_video``."""
    seam_jump, seam_ratio = metrics.seam(control_points)
    mean_jitter, p95_jitter = metrics.jitter(points)
    video_jitter, _ = metrics.jitter(in_video)
    return {
        "jitter": mean_jitter,
        "jitter_p95": p95_jitter,
        "popping": metrics.popping(points),
        "flicker": metrics.flicker(ink),
        "jitter_video": video_jitter,
        "seam_jump": seam_jump,
        "seam_ratio": seam_ratio,
    }


def _track_measures(
    tracks: Tracks | None,
    video: Video,
    where: Placement,
    ink: np.ndarray,
    points: tuple[np.ndarray, np.ndarray],
    scored: np.ndarray,
) -> dict[str, Any]:
    """The measures against ``tracks`` (None without them): compensated flicker, track error
    (canvas and video pixels) and compensated popping; ``points``: the stroke samples in
    canvas and video pixels."""
    names = ("flicker_compensated", "track_error", "popping_compensated", "track_error_video")
    if tracks is None:
        return dict.fromkeys(names)
    on_canvas, in_video = points
    positions, visible = canvas_tracks(tracks, video, where)
    video_positions, _ = tracks.video_positions(where.video_indices, video.size)
    found = (
        metrics.compensated_flicker(ink, positions, visible),
        metrics.track_error(on_canvas, positions, visible, scored),
        metrics.popping_compensated(on_canvas, positions, visible),
        metrics.track_error(in_video, np.nan_to_num(video_positions), visible, scored),
    )
    return dict(zip(names, found, strict=True))


def _edge_means(fidelity: list[tuple[float, float]], video_pixels: np.ndarray) -> dict[str, Any]:
    """Mean chamfer, precision and chamfer in video pixels (``video_pixels``: per canvas
    pixel, frame by frame) over the scored frames where each is finite."""
    chamfers = [c for c, _ in fidelity if np.isfinite(c)]
    in_video = [c * k for (c, _), k in zip(fidelity, video_pixels, strict=True)]
    in_video = [c for c in in_video if np.isfinite(c)]
    precisions = [p for _, p in fidelity if np.isfinite(p)]

    def mean(values: list[float]) -> float:
        return float(np.mean(values)) if values else float("nan")

    return {
        "edge_chamfer": mean(chamfers),
        "edge_precision": mean(precisions),
        "edge_chamfer_video": mean(in_video),
    }


def _shape(
    control_points: np.ndarray,
    widths: np.ndarray,
    masks: np.ndarray | None,
    placed_masks: np.ndarray | None,
    where: Placement,
    scored: np.ndarray,
) -> ShapeScores | None:
    """The shape measures of the ``scored`` frames' (F, S, P, 2) control points and (F, S)
    widths (canvas pixels): in video pixels against the video's masks, else on the canvas
    against the masks placed there, else None."""
    points = stroke_samples(control_points, per_segment=SHAPE_SAMPLES)
    if masks is not None:
        boxes = where.boxes[scored]
        in_video = CanvasBox(boxes[:, None, None, :], where.size).to_video(points)
        return shape_scores(in_video, widths * boxes[:, 2:3] / where.size, masks[scored])
    if placed_masks is not None:
        return shape_scores(points, widths, placed_masks[scored])
    return None


def encoder_similarity(
    encoder: Encoder,
    ink: np.ndarray,
    frames: np.ndarray,
    masks: np.ndarray | None,
    rows: np.ndarray,
    device: str,
) -> float:
    """Mean cosine similarity of sketch and frame (object on white where masks are given)."""
    import torch

    if masks is not None:
        frames = np.where(masks[rows][..., None], frames, 255).astype(np.uint8)
    targets = torch.from_numpy(frames).permute(0, 3, 1, 2).float().div(255).to(device)
    sketches = torch.from_numpy(ink).float().to(device)[:, None].expand(-1, 3, -1, -1)
    similarities = []
    for first in range(0, len(rows), RENDER_CHUNK):
        part = slice(first, first + RENDER_CHUNK)
        with torch.no_grad():
            a = encoder.encode(sketches[part]).embedding
            b = encoder.encode_targets(targets[part]).embedding
        similarities.append(torch.nn.functional.cosine_similarity(a, b, dim=-1).cpu().numpy())
    return float(np.concatenate(similarities).mean())
