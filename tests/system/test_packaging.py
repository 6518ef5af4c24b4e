"""The distribution ships every package folder of src/ (found by setuptools, no list to keep),
and its wheels build without a setuptools warning."""

from __future__ import annotations

import sys
from pathlib import Path

from tests.support import REPO

ROOT = REPO
SRC = ROOT / "src"
PACKAGES = ("dmt_core", "dmt_plugins", "dmt_cli")  # each in the folder src/<its name>


def load_pyproject() -> dict:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_the_source_folders_are_the_packages() -> None:
    assert sorted(p.name for p in SRC.iterdir() if (p / "__init__.py").is_file()) == sorted(
        PACKAGES
    )


def test_builtins_register_through_the_entry_point_group() -> None:
    entry_points = load_pyproject()["project"]["entry-points"]["dmt"]
    # Every folder of plugins registers itself: a plugin kind's, or a command's.
    folders = [SRC / "dmt_plugins", SRC / "dmt_plugins" / "commands"]
    registering = {
        ".".join(p.relative_to(SRC).parts)
        for folder in folders
        for p in folder.iterdir()
        if (p / "__init__.py").exists() and p.name != "commands"
    }
    assert set(entry_points.values()) == registering


#: What a wheel is built from (the rest of the checkout is not packaged).
SOURCES = ("src", "pyproject.toml", "README.md", "LICENSE")


def build_wheel(source: Path, into: Path) -> tuple[Path, str]:
    """The wheel of the project in ``source`` (offline: this environment's setuptools), and
    the build's output."""
    import subprocess

    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            str(source),
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "-w",
            str(into),
            "-v",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    (wheel,) = into.glob("*.whl")
    return wheel, done.stdout + done.stderr


def setuptools_warnings(output: str) -> list[str]:
    """Lines of a build's output that are setuptools warnings (``...Warning: ...``,
    ``Package would be ignored``)."""
    import re

    pattern = re.compile(r"\w+Warning\b|would be ignored|is deprecated")
    return [line.strip() for line in output.splitlines() if pattern.search(line)]


def test_the_wheels_build_without_a_warning_and_ship_their_files(tmp_path: Path) -> None:
    import shutil
    import zipfile

    def copied(names: tuple[str, ...], origin: Path, into: Path) -> Path:
        # Built from a copy: a build writes build/ and *.egg-info beside its sources.
        into.mkdir()
        for name in names:
            if (origin / name).is_dir():
                skip = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
                shutil.copytree(origin / name, into / name, ignore=skip)
            else:
                shutil.copy(origin / name, into / name)
        return into

    source = copied(SOURCES, ROOT, tmp_path / "source")
    wheel, output = build_wheel(source, tmp_path / "dist")
    assert setuptools_warnings(output) == []
    names = zipfile.ZipFile(wheel).namelist()
    packages = {p.parent.relative_to(SRC).as_posix() for p in SRC.rglob("__init__.py")}
    assert packages <= {n.rpartition("/")[0] for n in names}, "packages missing"
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    templates = {p.relative_to(SRC).as_posix() for p in (SRC / "dmt_cli").rglob("*.tmpl")}
    assert templates <= set(names), "templates missing"
    page = {f"dmt_plugins/commands/studio/page/{n}" for n in ("index.html", "app.js", "style.css")}
    assert page <= set(names), "the studio's page is missing"
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    origin = ROOT / "examples" / "dmt-plugin-example"
    example = copied(("src", "pyproject.toml", "LICENSE"), origin, tmp_path / "example")
    wheel, output = build_wheel(example, tmp_path / "example-dist")
    assert setuptools_warnings(output) == []
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in zipfile.ZipFile(wheel).namelist())
