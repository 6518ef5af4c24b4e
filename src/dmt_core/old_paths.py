"""Where dmt_core's modules lived before they were grouped by concept, so that a plugin written
against the old paths (``from dmt_core.interfaces import BaseTracker``) keeps importing.

An old path is the new module itself, not a copy: ``dmt_core.interfaces is
dmt_core.plugin.interfaces``, so classes, ``isinstance`` and ``unittest.mock.patch`` agree
whichever path a plugin used. Nothing here is imported until an old path is.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import types

#: Old module name (under ``dmt_core.``) -> where it lives now (merged modules share one).
OLD_PATHS: dict[str, str] = {
    "interfaces": "plugin.interfaces",
    "hookspecs": "plugin.hookspecs",
    "registry": "plugin.registry",
    "validation": "plugin.validation",
    "options": "plugin.options",
    "lazy": "plugin.lazy",
    "frames": "data.frames",
    "video": "data.video",
    "tracks": "data.tracks",
    "animation": "data.animation",
    "archive": "data.archive",
    "text_files": "data.text_files",
    "atomic": "data.atomic",
    "samples": "data.samples",
    "bases": "motion.bases",
    "bezier": "motion.bezier",
    "trajectory": "motion.trajectory",
    "fitting": "motion.fitting",
    "canvas_path": "motion.canvas_path",
    "canvas_box": "motion.canvas_box",
    "saliency": "motion.saliency",
    "placement": "pipeline.placement",
    "export": "pipeline.export",
    "preview": "pipeline.preview",
    "mask_checks": "pipeline.mask_checks",
    "memory": "pipeline.memory",
    "augment": "pipeline.augment",
    "checks": "shape_checks",
    "pipeline.plugins": "pipeline.run_plugins",
    "pipeline.config": "pipeline.settings",
    "pipeline.run_options": "pipeline.settings",
    "pipeline.names": "pipeline.run_folder",
    "pipeline.saved_masks": "pipeline.run_folder",
}


class _OldPathFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Answers an old path with the module at its new one."""

    def find_spec(
        self, fullname: str, path: object = None, target: object = None
    ) -> importlib.machinery.ModuleSpec | None:
        prefix, _, old = fullname.partition(".")
        if prefix != "dmt_core" or old not in OLD_PATHS:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        old = spec.name.partition(".")[2]
        return importlib.import_module(f"dmt_core.{OLD_PATHS[old]}")

    def exec_module(self, module: types.ModuleType) -> None:
        """The module ran when its new path was imported."""


def install() -> None:
    """Let the old paths import (once per process)."""
    if not any(isinstance(finder, _OldPathFinder) for finder in sys.meta_path):
        sys.meta_path.append(_OldPathFinder())
