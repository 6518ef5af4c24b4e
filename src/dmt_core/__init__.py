"""dmt core: the types, plugin interfaces, hook specifications and registry of dmt.

The public names below are imported on first access, so ``import dmt_core`` stays cheap and
never imports torch.
"""

from __future__ import annotations

from dmt_core.plugin.hookspecs import hookimpl
from dmt_core.plugin.lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    "Tracks": "dmt_core.data.tracks",
    "Video": "dmt_core.data.video",
    "FrameRange": "dmt_core.data.frames",
    "SketchAnimation": "dmt_core.data.animation",
    "list_plugins": "dmt_core.plugin.registry",
    "get_plugin": "dmt_core.plugin.registry",
    "PluginRecord": "dmt_core.plugin.registry",
    "Registry": "dmt_core.plugin.registry",
    "Encoding": "dmt_core.plugin.interfaces",
    "LossContext": "dmt_core.plugin.interfaces",
    "PLUGIN_TYPES": "dmt_core.plugin.interfaces",
    "option": "dmt_core.plugin.options",
    "ProgressUpdate": "dmt_core.progress",
    "ProgressStage": "dmt_core.progress",
    "DmtError": "dmt_core.errors",
    "ShapeError": "dmt_core.errors",
    "FormatError": "dmt_core.errors",
    "InputError": "dmt_core.errors",
    "PluginError": "dmt_core.errors",
    "OptionError": "dmt_core.errors",
    "UnknownPluginError": "dmt_core.errors",
    "PluginConflictError": "dmt_core.errors",
    "OutputExistsError": "dmt_core.errors",
}

__all__ = ["__version__", "hookimpl", *_EXPORTS]


__getattr__, __dir__ = lazy_exports("dmt_core", _EXPORTS, globals())
