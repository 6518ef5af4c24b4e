"""Modules of earlier releases keep importing: a plugin written against the paths the docs once
gave (``from dmt_core.interfaces import BaseTracker``) gets the new modules themselves."""

from __future__ import annotations

import json
import subprocess
import sys

from dmt_core.old_paths import OLD_PATHS

SCRIPT = """
import importlib, json, sys
from dmt_core.old_paths import OLD_PATHS
same = {old: importlib.import_module("dmt_core." + old)
        is importlib.import_module("dmt_core." + new) for old, new in OLD_PATHS.items()}
from dmt_core.interfaces import BaseTracker
from dmt_core.options import option
from dmt_core.frames import WHOLE
from dmt_core import samples
from dmt_plugins.trackers.lk import LucasKanadeTracker
print(json.dumps({"same": same, "tracker": issubclass(LucasKanadeTracker, BaseTracker),
                  "samples": samples.__name__}))
"""


def test_every_old_path_is_its_new_module() -> None:
    """In a fresh interpreter, so that the old paths are imported first, before the new."""
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    answer = json.loads(done.stdout)
    assert answer["same"] == dict.fromkeys(OLD_PATHS, True)
    assert answer["tracker"] and answer["samples"] == "dmt_core.data.samples"


def test_an_unknown_module_is_still_not_found() -> None:
    import importlib

    import pytest

    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("dmt_core.no_such_module")
