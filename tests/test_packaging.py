"""The distribution ships every package folder (the explicit list in pyproject.toml)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"dmt_core": "dmt_core", "dmt_plugins": "plugins", "dmt_cli": "cli"}


def load_pyproject() -> dict:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_package_folder_is_listed() -> None:
    listed = set(load_pyproject()["tool"]["setuptools"]["packages"])
    found = set()
    for package, folder in FOLDERS.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            relative = init.parent.relative_to(ROOT / folder)
            found.add(".".join([package, *relative.parts]))
    assert found == listed, f"add to [tool.setuptools] packages: {sorted(found - listed)}"


def test_builtins_register_through_the_entry_point_group() -> None:
    entry_points = load_pyproject()["project"]["entry-points"]["dmt"]
    subpackages = {p.name for p in (ROOT / "plugins").iterdir() if (p / "__init__.py").exists()}
    assert {v.split(".")[-1] for v in entry_points.values()} == subpackages
