"""The options of what the exports look like, shared by ``dmt run``, ``dmt demo`` and
``dmt export`` so each means the same in all three."""

from __future__ import annotations

from typing import Any

import click

from dmt_core.placement import DEFAULT_PLACEMENT, PLACEMENTS


def output_options(function: Any) -> Any:
    """``--fps-out`` (the exports' frame rate; ``--fps`` is always the input's) and
    ``--placement``."""
    function = click.option(
        "--placement",
        type=click.Choice(PLACEMENTS),
        default=DEFAULT_PLACEMENT,
        show_default=True,
        help="Where the exports draw the sketch: crop = the square canvas it was optimised on; "
        "video = the video's own frame, strokes where the object is.",
    )(function)
    return click.option(
        "--fps-out",
        type=click.FloatRange(min=0, min_open=True),
        help="Frame rate of the exports [default: the clip's].",
    )(function)
