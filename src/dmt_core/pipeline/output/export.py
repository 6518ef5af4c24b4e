"""Writing one animation through one or more exporters, all or nothing up front."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dmt_core.data.animation import SketchAnimation
from dmt_core.data.atomic import check_writable
from dmt_core.data.placement import DEFAULT_PLACEMENT, place
from dmt_core.errors import InputError
from dmt_core.progress import ProgressCallback, ProgressStage


def output_paths(exporters: Sequence[Any], folder: Path) -> list[Path]:
    """Where each exporter writes inside ``folder``: its ``stem + suffix``
    (:class:`~dmt_core.plugin.interfaces.Exporter`), whichever others are chosen beside it.

    Raises:
        InputError: two exporters would write the same file.
    """
    paths = [folder / f"{exporter.stem}{exporter.suffix}" for exporter in exporters]
    for first, path in enumerate(paths):
        if path in paths[first + 1 :]:
            other = exporters[paths.index(path, first + 1)]
            raise InputError(
                f"exporters {exporters[first].name!r} and {other.name!r} both write "
                f"{str(path)!r}: choose one, and write the other with `dmt export`"
            )
    return paths


def check_exports(animation: SketchAnimation, exporters: Sequence[Any], fps: float) -> None:
    """Each exporter's ``check`` (:meth:`dmt_core.plugin.interfaces.Exporter.check`): refuses,
    before anything is written, an animation one of them could not write."""
    for exporter in exporters:
        exporter.check(animation, fps)


def export_animation(
    animation: SketchAnimation,
    exporters: Sequence[Any],
    paths: Sequence[str | os.PathLike[str]],
    fps: float | None = None,
    force: bool = False,
    progress: ProgressCallback | None = None,
    placement: str = DEFAULT_PLACEMENT,
) -> list[Path]:
    """Export ``animation`` through each exporter to the matching path.

    Every path is checked before anything is written, so an existing output (without ``force``)
    or a missing folder stops the whole export with nothing written.

    Args:
        fps: output frame rate; defaults to the animation's source rate.
        force: overwrite existing outputs.
        placement: ``crop`` (the optimisation canvas) or ``video`` (the video's pixel frame,
            :func:`dmt_core.data.placement.in_video_frame`).
    """
    if len(exporters) != len(paths):
        raise ValueError(f"{len(exporters)} exporters but {len(paths)} paths")
    rate = animation.fps if fps is None else float(fps)
    if not rate > 0:
        raise InputError(f"output frame rate must be positive, got {fps!r}")
    targets = [check_writable(p, force) for p in paths]
    placed = place(animation, placement)
    check_exports(placed, exporters, rate)
    with ProgressStage(progress, "exporting", total=len(targets)) as stage:
        for exporter, target in zip(exporters, targets, strict=True):
            exporter.export(placed, target, rate)
            stage.advance(file=target.name)
    return targets
