"""``dmt plugins new KIND NAME``: a ready plugin package to start from.

It writes ``pyproject.toml`` (the ``dmt`` entry point), ``src/<package>/`` (the hook and a
working plugin of that kind), ``tests/test_plugin.py`` (the kind's contract) and a README;
``pip install -e .`` and ``pytest`` in it pass as written. The plugin's name and summary are
written once, on its class (a command: its name on the click command, its summary in the
docstring). Templates live in ``templates/<kind>/`` beside this module.
"""

from __future__ import annotations

import keyword
import shutil
import string
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from dmt_cli.builtins import BUILTIN_COMMANDS
from dmt_core import __version__
from dmt_core.errors import InputError
from dmt_core.plugin.hookspecs import HOOK_OF_KIND
from dmt_core.plugin.interfaces import COMMAND, NAME_PATTERN, REGISTERED_KINDS
from dmt_core.plugin.registry import default_registry


@dataclass(frozen=True)
class Skeleton:
    """What a kind's package says about its plugin: the summary and how to use it."""

    summary: str
    usage: str


SKELETONS = {
    "tracker": Skeleton(
        "forward pyramidal Lucas-Kanade point tracks", "dmt run clip.mp4 --tracker {name} -o out"
    ),
    "masker": Skeleton(
        "the object is what differs from the border colour (plain grounds)",
        "dmt run clip.mp4 --masker {name} -o out",
    ),
    "encoder": Skeleton(
        "Sobel edges at two scales, pooled on a grid", "dmt run clip.mp4 --encoder {name} -o out"
    ),
    "rasterizer": Skeleton(
        "dense soft strokes: every pixel against points along every stroke",
        "dmt run clip.mp4 --rasterizer {name} -o out",
    ),
    "loss": Skeleton(
        "blurred grey level of the sketch against the frames'",
        "dmt run clip.mp4 --weight {name}=1 -o out",
    ),
    "exporter": Skeleton(
        "control points of every output frame as JSON",
        "dmt run clip.mp4 --exporter {name} -o out",
    ),
    COMMAND: Skeleton(
        "Strokes, duration and canvas of a .dmt animation, in one line.",
        "dmt {name} out/animation.dmt",
    ),
}
assert set(SKELETONS) == set(REGISTERED_KINDS), "a kind without a skeleton"


def new_package(kind: str, name: str, folder: Path | None = None) -> Path:
    """Write the package for plugin ``name`` of ``kind`` into ``folder`` (default
    ``./dmt-<name>``), which must not exist; returns it. Nothing is left behind on failure.

    Raises:
        InputError: an unknown kind, a bad or taken name, an existing folder.
    """
    if kind not in SKELETONS:
        raise InputError(f"unknown plugin kind {kind!r}; kinds: {', '.join(SKELETONS)}")
    if not NAME_PATTERN.match(name):
        raise InputError(
            f"plugin name {name!r} must match {NAME_PATTERN.pattern} (lower case, digits, '-')"
        )
    if kind == COMMAND and name in BUILTIN_COMMANDS:
        raise InputError(
            f"command {name!r} is one of dmt's own, which always wins over a plugin's: "
            "choose another name (`dmt --help` lists them)"
        )
    taken = [r for r in default_registry().records(kind) if r.name == name]
    if taken:
        owner = f"{taken[0].distribution} {taken[0].version}".strip()
        raise InputError(
            f"{kind} {name!r} is already registered by {owner}: choose another name "
            f"(`dmt plugins --type {kind}` lists the taken ones)"
        )
    folder = Path(folder or f"dmt-{name}")
    if folder.exists():
        raise InputError(f"{str(folder)!r} already exists: choose another folder with -o")
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}-", dir=folder.parent))
    try:
        _write(staging, kind, name)
        staging.rename(folder)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return folder


def _values(kind: str, name: str) -> dict[str, str]:
    words = name.replace("-", " ").split()
    skeleton = SKELETONS[kind]
    # NAME_PATTERN starts names with a letter, so both are identifiers.
    if kind == COMMAND:
        class_name = "_".join(words)
        if keyword.iskeyword(class_name):  # `dmt plugins new command import`
            class_name += "_command"
    else:
        class_name = "".join(w.capitalize() for w in words) + kind.capitalize()
    package = "dmt_" + name.replace("-", "_")
    return {
        "name": name,
        "kind": kind,
        "dist": f"dmt-{name}",
        "package": package,
        "class_name": class_name,
        "hook": HOOK_OF_KIND[kind],
        "summary": skeleton.summary.rstrip("."),
        "summary_sentence": skeleton.summary,
        "usage": "    " + skeleton.usage.format(name=name) + "   # use it",
        "dmt_version": __version__,
    }


def render_files(kind: str, name: str) -> dict[str, str]:
    """The package for plugin ``name`` of ``kind``: relative path -> text (no checks)."""
    values = _values(kind, name)
    templates = resources.files(__package__) / "templates"
    source = f"src/{values['package']}"
    targets = {
        "common/pyproject.toml.tmpl": "pyproject.toml",
        "common/README.md.tmpl": "README.md",
        "common/__init__.py.tmpl": f"{source}/__init__.py",
        f"{kind}/plugin.py.tmpl": f"{source}/plugin.py",
        f"{kind}/test_plugin.py.tmpl": "tests/test_plugin.py",
    }
    return {
        target: string.Template((templates / template).read_text(encoding="utf-8")).substitute(
            values
        )
        for template, target in targets.items()
    }


def _write(root: Path, kind: str, name: str) -> None:
    for relative, text in render_files(kind, name).items():
        target = root / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
