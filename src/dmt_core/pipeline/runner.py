"""One pipeline run from a clip to an output folder (animation.dmt, exports, tracks, run.json).

Every input is checked (plugins' masks and tracks included) before the output folder is
created, so a run refused for a bad input leaves nothing behind.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dmt_core import __version__
from dmt_core.data.animation import SketchAnimation
from dmt_core.data.atomic import atomic_path, check_writable
from dmt_core.data.placement import place
from dmt_core.data.tracks import Tracks
from dmt_core.data.video import Video
from dmt_core.errors import DmtError, InputError
from dmt_core.motion.trajectory import default_degree
from dmt_core.notes import collect_notes
from dmt_core.pipeline.canvas.prepare import Canvas, prepare
from dmt_core.pipeline.initialisation.initialise import (
    SPARE_SHIFT,
    density_map,
    initial_coefficients,
    initial_strokes,
    motion_heatmap,
    object_frames,
    shape_strokes,
    stroke_widths,
)
from dmt_core.pipeline.optimise.loop import Optimisation, OptimisationResult
from dmt_core.pipeline.optimise.objective import Problem
from dmt_core.pipeline.optimise.per_frame import optimise_per_frame
from dmt_core.pipeline.optimise.threads import torch_threads
from dmt_core.pipeline.output.export import check_exports, export_animation, output_paths
from dmt_core.pipeline.output.memory import peak_rss_mib, torch_peak_mib
from dmt_core.pipeline.output.run_folder import (
    ANIMATION_NAME,
    CHECKPOINT_NAME,
    MASKS_NAME,
    RECORD_NAME,
    TRACKS_NAME,
    save_canvas_masks,
)
from dmt_core.pipeline.settings.run_config import OutputSettings, RunConfig
from dmt_core.pipeline.settings.run_plugins import Plugins
from dmt_core.plugin.interfaces import Encoder
from dmt_core.progress import ProgressCallback, ProgressUpdate

if TYPE_CHECKING:
    from dmt_core.pipeline.settings.selection import RunSelection

#: What a run writes besides its exports.


@dataclass(frozen=True)
class RunResult:
    """animation: the result; outputs: the animation and the exporters' files, what the user
    asked for (the run's own files beside them, run.json, tracks.npz, masks.npz and the
    checkpoint, are named in :mod:`~dmt_core.pipeline.output.run_folder`); record: run.json's
    content."""

    animation: SketchAnimation
    outputs: list[Path]
    record: dict[str, Any]


#: How a run writes its folder unless told otherwise.
DEFAULT_OUTPUT = OutputSettings()


class OptimisationStopped(DmtError):
    """The optimisation gave up (repeated non-finite steps); the outputs hold its last good
    state."""


def run(
    video: Video,
    output: Path,
    plugins: Plugins,
    config: RunConfig,
    settings: OutputSettings = DEFAULT_OUTPUT,
    tracks: Tracks | None = None,
    progress: ProgressCallback | None = None,
) -> RunResult:
    """Run the method on ``video`` and write everything into the folder ``output``.

    Args:
        plugins: the plugin instances (:meth:`Plugins.create` builds the defaults); the losses
            used are those with a non-zero weight in ``config.weights``.
        settings: how the folder is written: replacing it, resuming its checkpoint (refused
            unless made with the same configuration, plugins and tracks), the exports' frame
            rate and placement (``animation.dmt`` always keeps the optimisation canvas).
        tracks: use these (any tracks file dmt writes, covering the frames used) instead of
            running the tracker.

    Raises:
        InputError: a bad input (nothing is written then).
        OptimisationStopped: after repeated non-finite steps; the outputs were written from the
            last good state first, and run.json says why (``stopped``, ``events``).
    """
    started = time.perf_counter()
    plugins.validate()
    losses = used_losses(plugins, config)  # an empty objective is refused before any work
    export_targets = output_paths(plugins.exporters, output)
    _check_output(output, export_targets, settings.force or settings.resume)
    with collect_notes() as notes:
        canvas = prepare(video, plugins.masker, plugins.tracker, tracks, config, progress)
    timings = {"prepare_s": time.perf_counter() - started}
    problem, degree = initial_problem(canvas, plugins, config, losses)

    def sketch_of(coefficients: np.ndarray) -> SketchAnimation:
        return _animation(coefficients, problem, canvas, config, video, plugins, problem.basis)

    # The exports refuse what they cannot write now, not after the optimisation: the initial
    # trajectories have the final animation's strokes, duration and frame rate.
    initial = place(sketch_of(problem.coefficients), settings.placement)
    check_exports(initial, plugins.exporters, settings.fps_out or canvas.fps)
    timings["initialise_s"] = time.perf_counter() - started - timings["prepare_s"]
    output.mkdir(parents=True, exist_ok=True)
    watched = _showing_animations(progress, sketch_of)
    with collect_notes() as said:
        result, basis = _optimise(problem, canvas, plugins, config, output, settings, watched)
    notes += said
    timings["optimise_s"] = sum(h["seconds"] for h in result.history)
    animation = _animation(result.coefficients, problem, canvas, config, video, plugins, basis)
    written = _write_results(output, animation, canvas, plugins, export_targets, settings, progress)
    timings["total_s"] = time.perf_counter() - started
    record = {
        **run_record(config, plugins, problem, canvas, degree, result, timings),
        "notes": notes,
        "placement": settings.placement,
    }
    with atomic_path(output / RECORD_NAME, force=True) as temp:
        temp.write_text(json.dumps(record, indent=2) + "\n")
    _refuse_stopped(result, output)
    return RunResult(animation, [output / ANIMATION_NAME, *written], record)


def _refuse_stopped(result: OptimisationResult, output: Path) -> None:
    """:class:`OptimisationStopped` where the loop gave up (its outputs are written)."""
    if result.outcome.stopped:
        raise OptimisationStopped(
            f"optimisation stopped: {result.outcome.stopped}; the last good animation is saved "
            f"in {str(output)!r} (run.json has the details); try a lower --lr"
        )


def _write_results(
    output: Path,
    animation: SketchAnimation,
    canvas: Canvas,
    plugins: Plugins,
    export_targets: list[Path],
    settings: OutputSettings,
    progress: ProgressCallback | None,
) -> list[Path]:
    """The animation, the tracks and masks used, and the exports into ``output``; returns the
    exports' files."""
    animation.save(output / ANIMATION_NAME, force=True)
    canvas.tracks.save(output / TRACKS_NAME, force=True)
    save_canvas_masks(output / MASKS_NAME, canvas.masks, plugins.masker.name)
    return export_animation(
        animation,
        plugins.exporters,
        export_targets,
        fps=settings.fps_out,
        force=settings.force or settings.resume,
        progress=progress,
        placement=settings.placement,
    )


def _check_output(output: Path, export_targets: list[Path], force: bool) -> None:
    """Every file the run writes may be written, without creating anything yet."""
    if output.exists() and not output.is_dir():
        raise InputError(f"output {str(output)!r} is a file; give a folder (-o OUTDIR)")
    if not output.is_dir():
        existing = next(p for p in output.parents if p.exists())
        check_writable(existing / output.name, force=False)
        return
    for path in [output / n for n in (ANIMATION_NAME, TRACKS_NAME, RECORD_NAME)]:
        check_writable(path, force)
    for path in export_targets:
        check_writable(path, force)


def initial_problem(
    canvas: Canvas, plugins: Plugins, config: RunConfig, losses: dict[str, Any]
) -> tuple[Problem, int]:
    """The paper's initialisation (4.3-4.4) as the problem the optimisation starts from, with
    ``losses`` (:func:`used_losses`), and the trajectory degree used."""
    rng = np.random.default_rng(config.seed)
    first = canvas.frames[0]
    motion = motion_heatmap(canvas.tracks, config.size)
    placed = between = None
    if config.initialisation == "shape":
        found = shape_strokes(
            canvas.tracks,
            first,
            canvas.masks[0],
            motion,
            config.strokes,
            rng,
            config.motion_weight,
            (0.0, SPARE_SHIFT),
        )
        if found is not None:
            placed, between = found
    if placed is None:  # the paper's density, also where the first frame shows no shape
        saliency = plugins.encoder.saliency(first)
        density = density_map(first, saliency, motion, canvas.masks[0], config.motion_weight)
        placed = initial_strokes(canvas.tracks, density, config.strokes, rng)
    chosen, offsets = placed
    degree = config.degree or default_degree(len(canvas.frames))
    basis = config.basis_for(len(canvas.frames))
    boxes = object_frames(canvas.masks)
    coefficients = initial_coefficients(canvas.tracks, chosen, offsets, degree, basis, boxes)
    spares = None
    if between is not None:
        spares = initial_coefficients(canvas.tracks, *between, degree, basis, boxes)
    widths = stroke_widths(canvas.masks, config.width_max, config.strokes)
    if canvas.loop:  # the closing frame is the first: no width jump at the seam
        widths[-1] = widths[0]
    problem = Problem(
        coefficients=coefficients,
        widths=widths,
        frames=canvas.frames,
        track_positions=canvas.tracks.positions,
        track_visible=canvas.tracks.visible,
        rasterizer=plugins.rasterizer,
        encoder=plugins.encoder,
        losses=losses,
        weights=config.weights,
        targets=shape_drawings(canvas) if uses_drawings(plugins, config) else None,
        spares=spares,
        coarse_encoder=coarse_encoder(plugins.encoder, config),
        masks=canvas.masks,
        basis=basis,
    )
    return problem, degree


def coarse_encoder(encoder: Encoder, config: RunConfig) -> Encoder | None:
    """The encoder of the early steps (``config.coarse_size``), or None: off, not smaller than
    the size the encoder works at (its own, else the canvas), or an encoder of one size."""
    full = min(encoder.input_size or (config.size, config.size))
    if not config.coarse_size or config.coarse_size >= full:
        return None
    return encoder.at_size(config.coarse_size)


def uses_drawings(plugins: Plugins, config: RunConfig) -> bool:
    """Whether the encoder compares the sketch with the frames' shape drawings."""
    if config.targets == "auto":
        return bool(plugins.encoder.prefers_drawings)
    return config.targets == "drawings"


def shape_drawings(canvas: Canvas) -> np.ndarray:
    """(T, S, S, 3) uint8: each canvas frame's shape drawing
    (:mod:`dmt_core.pipeline.initialisation.drawing`), drawn on every core (OpenCV lets go of the
    GIL; on 2 cores 1.7x faster, the same arrays)."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    from dmt_core.pipeline.initialisation.drawing import shape_drawing

    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        return np.stack(list(pool.map(shape_drawing, canvas.frames, canvas.masks)))


def used_losses(plugins: Plugins, config: RunConfig) -> dict[str, Any]:
    """The losses with a non-zero weight, in the weights' order.

    Raises:
        InputError: a weighted loss has no instance in ``plugins.losses``, or every weight is
            0 while there are iterations to run (an empty objective).
    """
    weighted = [name for name, weight in config.weights.items() if weight != 0]
    if not weighted and config.iterations:
        raise InputError(
            f"every loss weight is 0 ({', '.join(config.weights) or 'no losses'}): there is "
            "nothing to optimise; give one a weight (e.g. --weight geometric=1) or --iterations 0"
        )
    missing = [name for name in weighted if name not in plugins.losses]
    if missing:
        raise InputError(
            f"no loss plugin for weighted loss {', '.join(missing)}; losses given: "
            f"{', '.join(plugins.losses) or 'none'}"
        )
    return {name: plugins.losses[name] for name in weighted}


def _optimise(
    problem: Problem,
    canvas: Canvas,
    plugins: Plugins,
    config: RunConfig,
    output: Path,
    settings: OutputSettings,
    progress: ProgressCallback | None,
) -> tuple[OptimisationResult, str]:
    """The configured representation's optimisation; returns its result and the basis the
    coefficients are in."""
    with torch_threads(config.threads):
        if config.representation == "per-frame":
            return optimise_per_frame(problem, config, progress), "bspline"
        identity = {
            "config": config.record(len(canvas.frames)),
            "plugins": plugins.describe(),
            "tracks": canvas.tracks.digest(),
        }
        checkpoint = output / CHECKPOINT_NAME
        loop = Optimisation(problem, config, checkpoint, settings.checkpoint_every, identity)
        if settings.resume:
            loop.resume()
        return loop.run(progress), problem.basis


def _showing_animations(
    progress: ProgressCallback | None, animation: Callable[[np.ndarray], SketchAnimation]
) -> ProgressCallback | None:
    """``progress`` whose updates' snapshots return the sketch ``animation`` of the
    coefficients the optimisation's snapshots return."""
    if progress is None:
        return None

    def report(update: ProgressUpdate) -> None:
        taken = update.snapshot
        if taken is not None:
            update = dataclasses.replace(update, snapshot=lambda: animation(taken()))
        progress(update)

    return report


def _animation(
    coefficients: np.ndarray,
    problem: Problem,
    canvas: Canvas,
    config: RunConfig,
    video: Video,
    plugins: Plugins,
    basis: str,
) -> SketchAnimation:
    return SketchAnimation(
        coefficients,
        problem.widths,
        (config.size, config.size),
        len(canvas.played) / canvas.fps,
        canvas.fps,
        basis,
        metadata={
            "seed": config.seed,
            "source": str(video.path),
            "plugins": plugins.describe_singles(),
            # Where the canvas lies in the video, so the animation alone can be evaluated.
            "canvas": {
                "video_indices": canvas.played.tolist(),
                **canvas.path.record_fields(),
                "video_size": list(video.size),
            },
        },
    )


def run_record(
    config: RunConfig,
    plugins: Plugins,
    problem: Problem,
    canvas: Canvas,
    degree: int,
    result: OptimisationResult,
    timings: dict[str, float],
) -> dict[str, Any]:
    """What run.json holds (docs/pipeline.md)."""
    return {
        "config": config.record(len(canvas.frames)),
        "plugins": plugins.describe_singles(),
        "exporters": [e.name for e in plugins.exporters],
        "losses_used": list(problem.losses),
        "targets": "frames" if problem.targets is None else "drawings",
        "loss_plugins": plugins.describe()["losses"],
        "frames": {
            "video_indices": canvas.played.tolist(),
            "fps": canvas.fps,
            **canvas.path.record_fields(),
        },
        # frame_share: of the video frame, every frame of the range (the note's figure);
        # canvas_share: of the canvas, the frames used (what sets the stroke widths).
        "masks": {
            "masker": plugins.masker.name,
            "frame_share": round(canvas.frame_share, 4),
            "canvas_share": round(float(canvas.masks.mean()), 4),
            "problems": [
                {"kind": problem.kind, "frames": list(problem.frames)}
                for problem in canvas.mask_problems
            ],
        },
        "degree": degree,
        "timings": {k: round(v, 3) for k, v in timings.items()},
        "peak_rss_mib": peak_rss_mib(),
        "peak_torch_mib": torch_peak_mib(config.device),
        "python": platform.python_version(),
        "dmt_version": __version__,
        "torch_version": torch_version(),
        "losses": [{k: round(v, 6) for k, v in h.items()} for h in result.history],
        "events": result.outcome.events,
        "stopped": result.outcome.stopped,
        "checks": [[step, round(loss, 6)] for step, loss in result.outcome.checks],
        "settled": result.outcome.settled,
    }


def torch_version() -> str:
    import torch

    return str(torch.__version__)


def run_selection(
    video_path: Path,
    output: Path,
    selection: RunSelection,
    *,
    tracks: Path | None = None,
    progress: ProgressCallback | None = None,
) -> RunResult:
    """What ``dmt run`` does once its options are resolved: open the clip (at the ``[run]``
    table's frame rate), choose its masks, create the plugins and run.

    Args:
        selection: the settings and plugins (:func:`~dmt_core.pipeline.settings.selection.resolve`).
        tracks: a tracks file to use instead of tracking.

    Raises:
        OptionError: masks that cannot go with the masker chosen.
        DmtError: an input that cannot be used, or the run's own errors.
    """
    video = Video.open(video_path, fps=selection.config.fps)
    plugins = selection.create_plugins(len(video))  # run() validates them before anything else
    loaded = Tracks.load(tracks) if tracks is not None else None
    return run(video, output, plugins, selection.config, selection.output, loaded, progress)
