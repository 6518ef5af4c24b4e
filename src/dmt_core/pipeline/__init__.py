"""The sketch-animation pipeline (paper sections 4.1-4.5): video in, vector animation out.

:func:`run` composes the plugins: masks and tracks of the clip's frame range, a motion-aware
density map, strokes initialised on sampled tracks with fitted trajectories, then Adam on the
trajectory coefficients against the weighted losses, frame chunks backpropagated one at a time::

    from pathlib import Path
    from dmt_core import Video
    from dmt_core.pipeline import Plugins, RunConfig, run

    result = run(Video.open("clip.mp4"), Path("out/clip"), Plugins.create(), RunConfig())

or, from the values a command line or a config file gives
(:mod:`~dmt_core.pipeline.settings.selection`)::

    from dmt_core.pipeline import resolve, run_layers, run_selection

    selection = resolve(run_layers({"run": {"strokes": 24}, "tracker": {"name": "flow"}}))
    result = run_selection(Path("clip.mp4"), Path("out/clip"), selection)

The names below are imported on first access, so importing this package (for its defaults or
configuration) never imports torch.
"""

from __future__ import annotations

from dmt_core.plugin.lazy import lazy_exports

_EXPORTS = {
    "RunConfig": "dmt_core.pipeline.settings.run_config",
    "OutputSettings": "dmt_core.pipeline.settings.run_config",
    "PAPER_WEIGHTS": "dmt_core.pipeline.settings.run_config",
    "DEFAULT_WEIGHTS": "dmt_core.pipeline.settings.run_config",
    "Plugins": "dmt_core.pipeline.settings.run_plugins",
    "DEFAULT_PLUGINS": "dmt_core.pipeline.settings.run_plugins",
    "DEFAULT_EXPORTERS": "dmt_core.pipeline.settings.run_plugins",
    "RunResult": "dmt_core.pipeline.runner",
    "OptimisationStopped": "dmt_core.pipeline.runner",
    "run": "dmt_core.pipeline.runner",
    "run_selection": "dmt_core.pipeline.runner",
    "Layer": "dmt_core.pipeline.settings.selection",
    "RunSelection": "dmt_core.pipeline.settings.selection",
    "resolve": "dmt_core.pipeline.settings.selection",
    "run_layers": "dmt_core.pipeline.settings.selection",
}

__all__ = list(_EXPORTS)


__getattr__, __dir__ = lazy_exports("dmt_core.pipeline", _EXPORTS, globals())
