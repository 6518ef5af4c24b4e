"""Presets: named sets of settings a run starts from (``RunConfig.quality``).

A preset is a layer of the same TOML-shaped tables as a ``--config`` file (``[run]``, a plugin
type's table with its ``name`` and options), placed beneath the config file's: the config file
and the command line still win over it, and a plugin option of the preset belongs to the
plugin it names only (choose another and it is unused), as a config file's do.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: ``quality`` -> its tables. ``draft``: a sketch to judge within 10 s of an 80-frame clip
#: (docs/pipeline.md): every second frame, at most 80 steps, 300 tracked points, the encoder
#: at 128 px, the SVG alone (``dmt export`` makes any other format from its animation.dmt).
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "full": {},
    "draft": {
        "run": {"stride": 2, "iterations": 80},
        "tracker": {"name": "lk", "points": 300},
        "encoder": {"name": "kornia", "size": 128},
        "exporter": {"names": ["svg"]},
    },
}


def quality_of(*layers: Mapping[str, Any]) -> str:
    """The ``[run]`` table's ``quality`` of the last layer that sets it, else ``"full"``."""
    chosen = "full"
    for layer in layers:
        run = layer.get("run")
        if isinstance(run, Mapping) and "quality" in run:
            chosen = str(run["quality"])
    return chosen
