"""``dmt strokes ANIMATION``: one line per stroke of a sketch animation (a command from a
plugin package, registered with ``dmt_register_commands``).

Prints each stroke's mean width and how far its control points travel over the clip, as CSV
(``stroke,mean_width,travel``, pixels), the quickest way to see which strokes carry the motion.
"""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("animation", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--fps-out", type=click.FloatRange(min=0, min_open=True), help="Sampling frame rate.")
def strokes(animation: Path, fps_out: float | None) -> None:
    """Per-stroke mean width and control-point travel of ANIMATION (a .dmt file), as CSV."""
    import numpy as np

    from dmt_core.data.animation import SketchAnimation

    loaded = SketchAnimation.load(animation)  # a bad file raises a DmtError: one line
    times = loaded.frame_times(fps_out)
    points = loaded.control_points(times)  # (T, S, P, 2)
    travel = np.linalg.norm(np.diff(points, axis=0), axis=-1).sum(axis=0).mean(axis=-1)  # (S,)
    widths = loaded.widths_at(times).mean(axis=0)  # (S,)
    click.echo("stroke,mean_width,travel")
    for index, (width, moved) in enumerate(zip(widths, travel, strict=True)):
        click.echo(f"{index},{width:.3f},{moved:.3f}")
