"""One pipeline run from a clip to an output folder (animation.dmt, exports, tracks, run.json)."""

from __future__ import annotations

import json
import platform
import resource
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dmt_core import __version__
from dmt_core.animation import SketchAnimation
from dmt_core.atomic import atomic_path
from dmt_core.errors import DmtError
from dmt_core.export import export_animation, output_paths
from dmt_core.pipeline.checkpoint import CHECKPOINT_NAME
from dmt_core.pipeline.config import RunConfig
from dmt_core.pipeline.initialise import (
    density_map,
    initial_coefficients,
    initial_strokes,
    motion_heatmap,
    stroke_widths,
)
from dmt_core.pipeline.optimise import optimise
from dmt_core.pipeline.per_frame import optimise_per_frame
from dmt_core.pipeline.prepare import prepare
from dmt_core.progress import ProgressCallback
from dmt_core.saliency import spectral_residual
from dmt_core.tracks import Tracks
from dmt_core.trajectory import default_degree
from dmt_core.video import Video


@dataclass(frozen=True)
class RunResult:
    animation: SketchAnimation
    outputs: list[Path]
    record: dict[str, Any]


def run(
    video: Video,
    output: Path,
    plugins: dict[str, Any],
    config: RunConfig,
    tracks: Tracks | None = None,
    fps_out: float | None = None,
    force: bool = False,
    progress: ProgressCallback | None = None,
    resume: bool = False,
    checkpoint_every: int = 50,
) -> RunResult:
    """Run the method on ``video`` and write everything into the folder ``output``.

    Args:
        plugins: ``tracker``, ``masker``, ``encoder``, ``rasterizer`` instances, ``exporters``
            (a list) and ``losses`` (name -> instance, weighted by ``config.weights``).
        tracks: use these instead of running the tracker.
        resume: continue from ``output/checkpoint.npz`` (same settings; outputs may be replaced).
        checkpoint_every: iterations between checkpoints (also written on interruption).

    Raises:
        OptimisationStopped: after repeated non-finite steps; the outputs were written from the
            last good state first, and run.json says why (``stopped``, ``events``).
    """
    started = time.perf_counter()
    timings: dict[str, float] = {}
    output.mkdir(parents=True, exist_ok=True)
    exporters = plugins["exporters"]
    export_targets = output_paths(exporters, output)
    from dmt_core.atomic import check_writable

    for path in [
        output / "animation.dmt",
        output / "tracks.npz",
        output / "run.json",
        *export_targets,
    ]:
        check_writable(path, force or resume)
    canvas = prepare(video, plugins["masker"], plugins["tracker"], tracks, config, progress)
    timings["prepare_s"] = time.perf_counter() - started
    rng = np.random.default_rng(config.seed)
    first = canvas.frames[0]
    saliency_of = getattr(plugins["encoder"], "saliency", None) or spectral_residual
    density = density_map(
        first,
        saliency_of(first),
        motion_heatmap(canvas.tracks, config.size),
        canvas.masks[0],
        config.motion_weight,
    )
    chosen, offsets = initial_strokes(canvas.tracks, density, config.strokes, rng)
    degree = config.degree or default_degree(len(canvas.frames))
    coefficients = initial_coefficients(canvas.tracks, chosen, offsets, degree, config.basis)
    widths = stroke_widths(canvas.masks, config.width_max, config.strokes)
    timings["initialise_s"] = time.perf_counter() - started - timings["prepare_s"]
    losses = {name: plugins["losses"][name] for name, w in config.weights.items() if w != 0}
    if config.representation == "per-frame":
        optimised, history, outcome = optimise_per_frame(
            coefficients, widths, canvas.frames, plugins, losses, config, progress
        )
        basis = "bspline"
    else:
        optimised, history, outcome = _optimise_dmt(
            coefficients,
            widths,
            canvas,
            plugins,
            losses,
            config,
            progress,
            output,
            checkpoint_every,
            resume,
        )
        basis = config.basis
    timings["optimise_s"] = sum(h["seconds"] for h in history)
    versions = {
        kind: _describe(plugin)
        for kind, plugin in plugins.items()
        if kind not in ("exporters", "losses")
    }
    animation = SketchAnimation(
        optimised,
        widths,
        (config.size, config.size),
        len(canvas.frames) / canvas.fps,
        canvas.fps,
        basis,
        metadata={
            "seed": config.seed,
            "source": str(video.path),
            "plugins": versions,
            # Where the canvas lies in the video, so the animation alone can be evaluated.
            "canvas": {"video_indices": canvas.indices.tolist(), "box": list(canvas.box)},
        },
    )
    animation.save(output / "animation.dmt", force=True)
    canvas.tracks.save(output / "tracks.npz", force=True)
    written = export_animation(
        animation, exporters, export_targets, fps=fps_out, force=force or resume, progress=progress
    )
    timings["total_s"] = time.perf_counter() - started
    record = {
        "config": config.as_dict(),
        "plugins": versions,
        "exporters": [e.name for e in exporters],
        "losses_used": list(losses),
        "frames": {
            "video_indices": canvas.indices.tolist(),
            "fps": canvas.fps,
            "crop_box": canvas.box,
        },
        "degree": degree,
        "timings": {k: round(v, 3) for k, v in timings.items()},
        "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "python": platform.python_version(),
        "dmt_version": __version__,
        "torch_version": torch_version(),
        "losses": [{k: round(v, 6) for k, v in h.items()} for h in history],
        "events": outcome.events,
        "stopped": outcome.stopped,
    }
    with atomic_path(output / "run.json", force=True) as temp:
        temp.write_text(json.dumps(record, indent=2) + "\n")
    if outcome.stopped:
        raise OptimisationStopped(
            f"optimisation stopped: {outcome.stopped}; the last good animation is saved in "
            f"{str(output)!r} (run.json has the details); try a lower --lr"
        )
    return RunResult(animation, [output / "animation.dmt", *written], record)


class OptimisationStopped(DmtError):
    """The optimisation gave up (repeated non-finite steps); the outputs hold its last good
    state."""


def _optimise_dmt(
    coefficients: np.ndarray,
    widths: np.ndarray,
    canvas: Any,
    plugins: dict[str, Any],
    losses: dict[str, Any],
    config: RunConfig,
    progress: ProgressCallback | None,
    output: Path,
    checkpoint_every: int,
    resume: bool,
) -> tuple[np.ndarray, list[dict[str, float]], Any]:
    return optimise(
        coefficients,
        widths,
        canvas.frames,
        canvas.tracks.positions,
        canvas.tracks.visible,
        plugins["rasterizer"],
        plugins["encoder"],
        losses,
        config.weights,
        config,
        progress,
        checkpoint=output / CHECKPOINT_NAME,
        checkpoint_every=checkpoint_every,
        resume=resume,
    )


def torch_version() -> str:
    import torch

    return str(torch.__version__)


def _describe(plugin: Any) -> dict[str, Any]:
    from dmt_core.options import format_value

    options = getattr(plugin, "options", None)
    values = {}
    if options is not None and hasattr(options, "__dataclass_fields__"):
        values = {k: format_value(getattr(options, k)) for k in options.__dataclass_fields__}
    return {"name": getattr(plugin, "name", type(plugin).__name__), "options": values}
